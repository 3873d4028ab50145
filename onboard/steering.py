"""Steering a certified gait on heading: the slow heading controller and the one steering path
that the executor and the studio's steered replay both run (as they share ``onboard.schedule``).

Why: on flat isotropic ground an open-loop formula's heading is neutral — whatever its ramp-in
left, drifting with 0.025 rad of its coefficients or 10 % of the friction — so a formula cannot
hold a line.  A gait file's steering block (schema v2) declares an input u that tapers the
swings of the joints (``shared.steering``); this module closes one slow loop through it.

:class:`HeadingController`: the heading error (reference − chassis heading − travel angle)
averaged over one gait period (the gait's own wobble does not enter), PI with anti-windup (the
integral stops while the request is saturated), the request limited to ±u_max.

:class:`Steerer`, cycle by cycle, by phase: RAMP_IN steers as RUNNING does when the block says
``steer_in_ramp_in`` (the default; else u stays 0 there); RUNNING steers while IMU
samples arrive, the controller updating every ``update_every`` cycles from the heading of the
newest sample (the heading is computed only then); no sample accepted for ``stale_cycles``
cycles in a row lets go (u held until then, then shaped to 0 within the certified rate and
acceleration, the gait running open-loop on; it takes control again when samples come back);
RAMP_OUT holds u.  With position fixes (a pose source), the heading it holds is the line's
turned toward the line by atan(cross-track / lookahead): line following; with the block's
``fix_time_constant`` the cross-track is that of the dead-reckoned position pulled toward each
fix with that time constant (the fixes' truth, slowly; the heading's promptness, at once: the
path answers a heading change late, and a loop on the raw fixes swings); not while waypoints
remain (a waypoint is reached, and planned to, on the fixes as they are: blended, the 5 m
square's first corner was judged missed).  Without them, the
line's heading alone, or, when the block says ``dead_reckoning``, the same law on a dead-reckoned
cross-track: from the newest fix (or from where RUNNING began) along the heading of travel at
the calibration's speed for the present u.  That sees the offset the robot gathers while it
turns onto its line (its heading cannot), though not a travel angle the world has changed.
After a commanded turn the line starts afresh where the robot is once the heading has settled
within 5° (heading only until then).  **Waypoints** (:meth:`Steerer.follow_waypoints`, in the
line's frame at arming): with a calibration, each waypoint is planned on the gait's turning
circles (:func:`onboard.turning.plan_to_point`: arc then straight, or straight then round when
the waypoint is inside the circle, the shorter way) and done when the robot comes within
``reach`` of it (given up after :meth:`Steerer._patience`); without one, the same law follows
each leg, from the previous waypoint (the first: where the first position was) to the next, and
a waypoint is done when the robot comes within ``reach`` of it, or when it has passed it along
the leg (then it is missed, by its closest approach); after the last, the last leg's line is
held.  Every u it returns comes through :class:`~shared.steering.InputShaper`, so it is
admissible for the certificate.  :func:`choose_start` picks, of several starts of one motion (a
gait and its mirror image), the one whose ramp-in leaves it nearest its line.  Units: rad, s.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from onboard.turning import MOST_TURN, TurnCircles, plan_to_point
from shared.gaitfile import Steering, TurnPoint
from shared.steering import InputShaper, wrap_angle

RAMP_IN, RUNNING, RAMP_OUT = "RAMP_IN", "RUNNING", "RAMP_OUT"
SETTLED = math.radians(5.0)  # rad of heading error at which a commanded turn has its new line
REACH = 0.5  # m: a waypoint this close is reached
# Learning the travel angle from fixes (a block's ``travel_from_fixes``): each sample is the
# direction of the chord over this many gait periods of fixes less the chassis heading's mean
# over them (whole periods: the gait's own wobble averages out), chords shorter than
# TRAVEL_MIN_CHORD m are not used, and the estimate follows the samples with a time constant of
# TRAVEL_TAU_PERIODS gait periods, never further than TRAVEL_MAX_DEPARTURE from the calibration.
TRAVEL_WINDOW_PERIODS = 2
TRAVEL_TAU_PERIODS = 4.0
TRAVEL_MIN_CHORD = 0.3
TRAVEL_MAX_DEPARTURE = math.radians(15.0)


def calibrated_speed(steering: Steering, u: float) -> float | None:
    """m/s the calibration measured at ``u`` (linear between its points, held beyond them);
    None without a calibration."""
    return _interpolated_speed(sorted(steering.calibration, key=lambda point: point.u), u)


def _interpolated_speed(points: list[TurnPoint], u: float) -> float | None:
    """:func:`calibrated_speed` over calibration ``points`` sorted by u."""
    if not points:
        return None
    if u <= points[0].u:
        return points[0].speed
    for low, high in itertools.pairwise(points):
        if u <= high.u:
            share = (u - low.u) / (high.u - low.u) if high.u > low.u else 1.0
            return low.speed + share * (high.speed - low.speed)
    return points[-1].speed


def predicted_start_errors(start_errors: Sequence[float], heading_offset: float) -> list[float]:
    """rad: each start's heading error when RUNNING begins on a line ``heading_offset`` rad
    counter-clockwise of the gait's, predicted as its block's ``start_error`` (measured on the
    gait's own line) plus the offset, wrapped."""
    return [wrap_angle(error + heading_offset) for error in start_errors]


def choose_start(start_errors: Sequence[float], heading_offset: float) -> int:
    """Which of several starts of one motion to run on a line ``heading_offset`` rad
    counter-clockwise of the gait's: the index whose :func:`predicted_start_errors` is the
    smallest in magnitude; the first on a tie.

    Why: the ramp-in turns a bend-twist sidewinder before steering has authority (EELS's
    twists roll its links: +14° in the searched formula's twist half), and a robot that must
    then turn ~30° onto its line while moving gathers 0.5–0.7 m.  The gait's mirror image
    turns the body the other way in its ramp-in, so one of the two starts nearer its line."""
    if not start_errors:
        raise ValueError("choose_start needs at least one start")
    predicted = [abs(e) for e in predicted_start_errors(start_errors, heading_offset)]
    return predicted.index(min(predicted))


@dataclass
class HeadingController:
    """Period-averaged heading error → requested u (PI, anti-windup, |u| ≤ u_max).

    :meth:`update` takes the heading error (rad, wrapped) once per command cycle of ``dt`` s."""

    kp: float  # u per rad
    ki: float  # u per rad·s
    u_max: float
    period: float  # s averaged over
    integral: float = 0.0  # rad·s
    _window: deque[float] = field(default_factory=deque)
    _sum: float = 0.0

    def __post_init__(self) -> None:
        values = (self.kp, self.ki, self.u_max, self.period)
        if not all(math.isfinite(v) and v >= 0 for v in values) or self.period <= 0:
            raise ValueError(f"controller settings must be finite, ≥ 0, period > 0: {self}")

    @classmethod
    def of(cls, steering: Steering) -> HeadingController:
        return cls(steering.kp, steering.ki, steering.u_max, steering.period)

    def reset(self) -> None:
        self.integral, self._sum = 0.0, 0.0
        self._window.clear()

    def update(self, error: float, dt: float) -> float:
        self._window.append(error)
        self._sum += error
        if len(self._window) > max(1, round(self.period / dt)):
            self._sum -= self._window.popleft()
        mean = self._sum / len(self._window)
        wanted = self.kp * mean + self.ki * self.integral
        pushing = abs(wanted) >= self.u_max and (wanted > 0) == (mean > 0)
        if not pushing:  # anti-windup: no integration while pushing against the limit
            self.integral += mean * dt
        wanted = self.kp * mean + self.ki * self.integral
        return max(-self.u_max, min(self.u_max, wanted))


@dataclass
class Steerer:
    """The steering path of one run: heading (or None) in, admissible (u, u̇) out."""

    steering: Steering
    dt: float  # s, the command period
    stale_cycles: int  # cycles without a heading before letting go
    reference: float | None = None  # rad: heading the chassis + travel angle is held on
    # Told (one line) when steering lets go or takes over again, and when line following
    # starts or stops.
    on_event: Callable[[str], None] | None = None
    missing: int = 0
    let_go: bool = False
    cycles: int = 0  # steering cycles so far
    turned: bool = False  # a heading change was commanded
    line_origin: tuple[float, float] | None = None  # m: the line's start (first fix or estimate)
    # m: where the robot is, as the newest fix says or as dead-reckoned on from it (or from
    # where RUNNING began: where the block's ramp_in_displacement puts it, or the origin);
    # None while there is neither.
    position: tuple[float, float] | None = None
    # The chassis heading at arming (rad), while the ramp-in's displacement is yet to be
    # reckoned from it: set by hold_line, spent by the first reckoning after it (a reckoning
    # started afresh after a lost heading starts at the origin: the robot is elsewhere).
    arming_heading: float | None = None
    cross_track: float = math.nan  # m, left of the line positive, at the last update
    following: bool = False  # the last update used a position fix
    reckoning: bool = False  # the last update used a dead-reckoned position
    settling: bool = False  # a commanded turn has not yet settled within SETTLED
    unreckoned: int = 0  # steering cycles since the position was last carried on
    # Waypoints (m, x along the line at arming, y to its left, from the first position), the
    # one being steered to, its closest approach so far, and how each done one ended.
    waypoints: tuple[tuple[float, float], ...] = ()
    reach: float = REACH
    leg: int = 0
    closest: float = math.inf
    route: list[tuple[int, float, bool]] = field(default_factory=list)  # (index, m, reached)
    route_heading: float = 0.0  # rad: the line the waypoints are placed on
    # m, in the positions' frame: the route's start (the first position), then each waypoint.
    route_points: list[tuple[float, float]] = field(default_factory=list)
    # The plan to the waypoint (with a calibration: its turning circles): the way it turns,
    # the heading held while it first goes straight (None: turning or aiming), s on this leg.
    plan_side: int | None = None
    straight_heading: float | None = None
    leg_time: float = 0.0
    error: float = math.nan  # rad, the last heading error (reference − heading − α)
    # rad: the travel angle α steered on: the calibration's, or learnt from fixes.
    travel_angle: float = field(init=False)
    controller: HeadingController = field(init=False)
    shaper: InputShaper = field(init=False)

    def __post_init__(self) -> None:
        self.controller = HeadingController.of(self.steering)
        self.shaper = InputShaper.of(self.steering)
        self.request = 0.0
        self._speeds = sorted(self.steering.calibration, key=lambda point: point.u)
        self._circles = TurnCircles.of(self.steering)
        if self._circles is not None:  # (m round the wider circle, m/s slowest) for _patience
            wider = max(r for r in (self._circles.left, self._circles.right) if math.isfinite(r))
            slowest = min(point.speed for point in self._speeds)
            self._loop = (2.0 * math.pi * wider, max(slowest, 1e-3))
        self.travel_angle = self.steering.travel_angle
        self._told_travel = False
        self._clock = 0.0  # s of controller updates
        self._track: deque[tuple[float, float, float, float]] = deque()  # t, x, y, heading

    def hold_line(self, heading_at_arming: float, offset: float = 0.0) -> None:
        """Reference: the gait's line (its ``line_heading`` from the chassis heading measured
        at arming), turned by ``offset`` rad (an operator's heading relative to the line)."""
        self.reference = wrap_angle(heading_at_arming + self.steering.line_heading + offset)
        self.arming_heading = heading_at_arming

    def follow_waypoints(
        self, waypoints: tuple[tuple[float, float], ...], reach: float = REACH
    ) -> None:
        """Steer through ``waypoints`` (m, in the frame of the line held now: x along it,
        y to its left, from where the first position puts the robot), each reached within
        ``reach`` m.  Needs positions: fixes, or a block that dead-reckons."""
        if self.reference is None:
            raise RuntimeError("no line to place waypoints on: hold_line first")
        if not all(math.isfinite(x) and math.isfinite(y) for x, y in waypoints):
            raise ValueError(f"waypoints must be finite: {waypoints}")
        if not (math.isfinite(reach) and reach > 0):
            raise ValueError(f"reach must be > 0 m, got {reach}")
        self.waypoints, self.reach, self.leg, self.closest = tuple(waypoints), reach, 0, math.inf
        self.route_heading = self.reference

    def _place_route(self, origin: tuple[float, float]) -> None:
        """The route in the positions' frame, from its start at ``origin``."""
        c, s = math.cos(self.route_heading), math.sin(self.route_heading)
        self.route_points = [origin] + [
            (origin[0] + c * x - s * y, origin[1] + s * x + c * y) for x, y in self.waypoints
        ]

    def _next_waypoint(self, position: tuple[float, float]) -> tuple[float, float, float]:
        """Advance past the waypoints done at ``position``; returns the leg being followed
        (the last one once all are done): its start (x, y) and heading (rad)."""
        points = self.route_points
        while True:
            leg = min(self.leg, len(self.waypoints) - 1)
            start, end = points[leg], points[leg + 1]
            bearing = math.atan2(end[1] - start[1], end[0] - start[0])
            if self.leg == len(self.waypoints):
                return start[0], start[1], bearing
            distance = math.hypot(end[0] - position[0], end[1] - position[1])
            self.closest = min(self.closest, distance)
            length = math.hypot(end[0] - start[0], end[1] - start[1])
            along = math.cos(bearing) * (position[0] - start[0]) + math.sin(bearing) * (
                position[1] - start[1]
            )
            if distance > self.reach and along < length:
                return start[0], start[1], bearing
            self._waypoint_done(distance <= self.reach, bearing, "passed")

    def _waypoint_done(self, reached: bool, bearing: float, missed: str) -> None:
        """Book the waypoint being steered to as reached (or, in the words ``missed``, not)
        and go on to the next leg (after the last, hold the line of bearing ``bearing``)."""
        self.route.append((self.leg, self.closest, reached))
        how = "reached" if reached else missed
        self._tell(
            f"waypoint {self.leg + 1} of {len(self.waypoints)} {how}, closest {self.closest:.2f} m"
        )
        self.leg += 1
        self.closest, self.leg_time = math.inf, 0.0
        self.plan_side, self.straight_heading = None, None
        if self.leg == len(self.waypoints):
            self._tell("route done: steering holds the last leg's line")
            self.reference = bearing

    def _patience(self, start: tuple[float, float], end: tuple[float, float]) -> float:
        """s a planned leg may take before its waypoint is given up: twice the leg and a full
        circle the wider way at the calibration's slowest speed."""
        loop, slowest = self._loop
        path = math.hypot(end[0] - start[0], end[1] - start[1]) + loop
        return 2.0 * path / slowest

    def _planned_reference(
        self, position: tuple[float, float], travel: float, elapsed: float
    ) -> float | None:
        """The heading of travel to hold on the way to the waypoint (:func:`plan_to_point` on
        the gait's turning circles), or None once the route is done.  A waypoint is done when
        the robot comes within ``reach`` of it, or missed when its leg has taken longer than
        :meth:`_patience`; it is not given up because the robot went past it."""
        assert self._circles is not None
        self.leg_time += elapsed
        while True:
            start, end = self.route_points[self.leg], self.route_points[self.leg + 1]
            dx, dy = end[0] - position[0], end[1] - position[1]
            distance = math.hypot(dx, dy)
            self.closest = min(self.closest, distance)
            if distance > self.reach and self.leg_time <= self._patience(start, end):
                break
            bearing = math.atan2(end[1] - start[1], end[0] - start[0])
            self._waypoint_done(distance <= self.reach, bearing, "given up")
            if self.leg == len(self.waypoints):
                return None
        bearing = math.atan2(end[1] - start[1], end[0] - start[0])
        self.cross_track = math.cos(bearing) * (position[1] - start[1]) - math.sin(bearing) * (
            position[0] - start[0]
        )
        c, s = math.cos(travel), math.sin(travel)
        plan = plan_to_point(c * dx + s * dy, c * dy - s * dx, self._circles, self.plan_side)
        if plan.side != self.plan_side:
            way = "left" if plan.side > 0 else "right"
            first = "straight on first, then " if plan.straight_first else ""
            self._tell(
                f"waypoint {self.leg + 1}: {first}turning {way}, {plan.length:.1f} m of path"
            )
        self.plan_side = plan.side
        if plan.straight_first:
            if self.straight_heading is None:
                self.straight_heading = travel
            return self.straight_heading
        self.straight_heading = None
        return travel + plan.side * min(plan.turn, MOST_TURN)

    def turn(self, change: float) -> None:
        """Move the reference by ``change`` rad (a commanded heading change)."""
        if self.reference is None:
            raise RuntimeError("no reference to turn: hold_line first")
        self.reference = wrap_angle(self.reference + change)
        self.turned = True
        self.settling = True  # the new line starts where the robot is once it has turned
        self.line_origin = None

    def _tell(self, text: str) -> None:
        if self.on_event is not None:
            self.on_event(text)

    def _estimate(
        self, phase: str, fix: tuple[float, float] | None, heading: float
    ) -> tuple[float, float] | None:
        """The position to steer on: the fix (in RUNNING with the block's
        ``fix_time_constant``, the reckoned position pulled toward it: :meth:`_corrected`; not
        while waypoints remain, which are reached and planned on the fixes as they are), or
        the last position dead-reckoned on, over the cycles since, along ``heading`` + the
        travel angle (RUNNING only, when the block asks for it and has a calibration); None:
        heading only."""
        if fix is not None:
            self.position = self._corrected(phase, fix, heading)
            self.unreckoned = 0
            return self.position
        speed = _interpolated_speed(self._speeds, self.shaper.u)
        if not self.steering.dead_reckoning or speed is None or phase != RUNNING:
            self.unreckoned = 0  # reckoning (re)starts from here
            return None
        start = self._reckoning_start() if self.position is None else self.position
        self.position = self._carried(start, speed, heading)
        self.unreckoned = 0
        return self.position

    def _carried(
        self, start: tuple[float, float], speed: float, heading: float
    ) -> tuple[float, float]:
        """``start`` carried on over the cycles since the position was last carried on, at
        ``speed`` m/s along ``heading`` + the travel angle: one step of dead reckoning."""
        step = speed * self.unreckoned * self.dt
        travel = heading + self.travel_angle
        return start[0] + step * math.cos(travel), start[1] + step * math.sin(travel)

    def _corrected(
        self, phase: str, fix: tuple[float, float], heading: float
    ) -> tuple[float, float]:
        """The position a fix gives: in RUNNING with the block's ``fix_time_constant`` τ (and
        no waypoint left to reach, and a position to carry on), the last position carried on
        (:meth:`_carried`) and pulled toward ``fix`` by 1 − exp(−elapsed / τ), a complementary
        filter whose correction has the time constant τ s whatever the fixes' rate; otherwise
        the fix as it is."""
        tau, last = self.steering.fix_time_constant, self.position
        routing = self.leg < len(self.waypoints)  # waypoints judged and planned on the fixes
        if tau <= 0 or phase != RUNNING or routing or last is None:
            return fix
        speed = _interpolated_speed(self._speeds, self.shaper.u)
        if speed is None:
            return fix
        x, y = self._carried(last, speed, heading)
        gain = 1.0 - math.exp(-self.unreckoned * self.dt / tau)
        return x + gain * (fix[0] - x), y + gain * (fix[1] - y)

    def _reckoning_start(self) -> tuple[float, float]:
        """Where reckoning starts: the first time after arming, where the ramp-in left the
        robot (m, from its place at arming) by the block's ``ramp_in_displacement`` turned by
        the chassis heading at arming, with the line through where it armed, so its offset at
        RUNNING counts (unless a turn was commanded meanwhile: that line starts once the turn
        has settled); otherwise, and without a displacement, the origin."""
        heading, self.arming_heading = self.arming_heading, None
        displacement = self.steering.ramp_in_displacement
        if heading is None or displacement is None:
            return 0.0, 0.0
        c, s = math.cos(heading), math.sin(heading)
        if self.line_origin is None and not self.turned:
            self.line_origin = (0.0, 0.0)
        return c * displacement[0] - s * displacement[1], s * displacement[0] + c * displacement[1]

    def _learn_travel(self, fix: tuple[float, float], heading: float) -> None:
        """One sample of the travel angle from the fixes of the last
        ``TRAVEL_WINDOW_PERIODS`` gait periods (the chord's direction less the chassis heading's
        circular mean over them), folded into :attr:`travel_angle` (module constants)."""
        period = self.steering.period
        track = self._track
        if not abs(self.error) <= SETTLED:  # turning onto a heading (or none yet): start again
            track.clear()
            return
        track.append((self._clock, fix[0], fix[1], heading))
        window = TRAVEL_WINDOW_PERIODS * period
        while len(track) > 1 and track[1][0] <= self._clock - window:
            track.popleft()  # keep the newest fix at least the window old, and those since
        t0, x0, y0, _ = track[0]
        if self._clock - t0 < window:
            return  # not yet whole periods of fixes
        dx, dy = fix[0] - x0, fix[1] - y0
        if math.hypot(dx, dy) < TRAVEL_MIN_CHORD:
            return
        mean = math.atan2(sum(math.sin(h) for *_, h in track), sum(math.cos(h) for *_, h in track))
        sample = wrap_angle(math.atan2(dy, dx) - mean)
        gain = self.steering.update_every * self.dt / (TRAVEL_TAU_PERIODS * period)
        learnt = self.travel_angle + min(1.0, gain) * wrap_angle(sample - self.travel_angle)
        calibrated = self.steering.travel_angle
        departure = wrap_angle(learnt - calibrated)
        departure = max(-TRAVEL_MAX_DEPARTURE, min(TRAVEL_MAX_DEPARTURE, departure))
        self.travel_angle = wrap_angle(calibrated + departure)
        if not self._told_travel and abs(departure) > math.radians(1.0):
            self._told_travel = True
            self._tell(
                f"travel angle learnt from fixes {math.degrees(self.travel_angle):+.1f}° "
                f"(calibrated {math.degrees(calibrated):+.1f}°)"
            )

    def _mode(self, following: bool, reckoning: bool) -> None:
        if following and not self.following:
            tau = self.steering.fix_time_constant
            blended = f" (fixes blended into the reckoned position over {tau:g} s)" if tau else ""
            self._tell(
                f"position fixes: steering follows the line by its cross-track error{blended}"
            )
        elif reckoning and not self.reckoning:
            self._tell("no position fix: steering holds the line on its dead-reckoned cross-track")
        elif not (following or reckoning) and (self.following or self.reckoning):
            self._tell("no position fix: steering holds the line's heading only")
        self.following, self.reckoning = following, reckoning

    def _reference(self, phase: str, fix: tuple[float, float] | None, heading: float) -> float:
        """The heading to hold: the line's, turned toward the line by the cross-track error
        when there is a position (a fix, or dead-reckoned); the first sets where the line
        starts, and after a commanded turn the first once the heading has settled."""
        reference = self.reference if self.reference is not None else 0.0
        if fix is not None and self.steering.travel_from_fixes:
            self._learn_travel(fix, heading)
        position = self._estimate(phase, fix, heading)
        self._mode(fix is not None, fix is None and position is not None)
        if position is None:
            return reference
        if self.settling:
            if abs(wrap_angle(reference - heading - self.travel_angle)) > SETTLED:
                return reference  # still turning onto the new heading
            self.settling = False
        if self.line_origin is None:
            self.line_origin = position
        if self.waypoints:
            if not self.route_points:
                self._place_route(position)
            if self._circles is not None and self.leg < len(self.waypoints):
                travel = heading + self.travel_angle
                every = self.steering.update_every * self.dt
                planned = self._planned_reference(position, travel, every)
                if planned is not None:
                    return planned
            x0, y0, bearing = self._next_waypoint(position)
            dx, dy = position[0] - x0, position[1] - y0
            self.cross_track = math.cos(bearing) * dy - math.sin(bearing) * dx
            return bearing - math.atan(self.cross_track / self.steering.lookahead)
        dx, dy = position[0] - self.line_origin[0], position[1] - self.line_origin[1]
        self.cross_track = math.cos(reference) * dy - math.sin(reference) * dx
        return reference - math.atan(self.cross_track / self.steering.lookahead)

    def update(
        self,
        phase: str,
        fresh: bool,
        heading: Callable[[], float | None],
        position: Callable[[], tuple[float, float] | None] | None = None,
    ) -> tuple[float, float]:
        """One cycle in ``phase``: ``fresh`` when an IMU sample was accepted this cycle;
        ``heading()`` the chassis heading from the newest sample (None: none to be had), and
        ``position()`` the newest fresh position fix (None: none), asked only on the cycles the
        controller updates."""
        shaper = self.shaper
        if self.reference is None or (phase == RAMP_IN and not self.steering.steer_in_ramp_in):
            return shaper.step(0.0, self.dt)
        if phase not in (RUNNING, RAMP_IN):  # RAMP_OUT: hold what it has
            return shaper.step(shaper.u, self.dt)
        self.missing = 0 if fresh else self.missing + 1
        if self.missing >= self.stale_cycles:
            if not self.let_go:
                self.let_go = True
                self._tell(
                    f"no heading for {self.missing} cycles: steering lets go (u "
                    f"{shaper.u:+.3f} → 0 within the certified rate), the gait runs open-loop"
                )
            return shaper.step(0.0, self.dt)
        if self.let_go:  # a sample again (missing was reset): take over afresh
            self._tell("heading back: steering takes over again")
            self.let_go = False
            self.controller.reset()
            self.cycles = 0
            self._track.clear()  # the fixes' chord spans the time without a heading
            if self.reckoning:  # where it went without a heading is unknown: a new line here
                self.position, self.line_origin, self.unreckoned = None, None, 0
            elif self.following:  # nothing was reckoned meanwhile: the next fix as it is
                self.position = None
        every = self.steering.update_every
        if self.cycles % every == 0:
            self._clock += every * self.dt
            measured = heading()
            if measured is not None:
                fix = None if position is None else position()
                reference = self._reference(phase, fix, measured)
                self.error = wrap_angle(reference - measured - self.travel_angle)
                self.request = self.controller.update(self.error, every * self.dt)
        self.cycles += 1
        if phase == RUNNING:  # the cycles a dead-reckoned position has to be carried over
            self.unreckoned += 1
        return shaper.step(self.request, self.dt)
