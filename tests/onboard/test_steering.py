"""onboard.steering: the period-averaged PI heading controller and the steering path by phase
(ramp-in at rest, steering, letting go on a lost heading and taking over again, ramp-out hold)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from onboard.steering import (
    HeadingController,
    Steerer,
    calibrated_speed,
    choose_start,
)
from onboard.turning import TURN_MARGIN, TurnCircles, plan_to_point
from shared.gaitfile import Steering


def _block(**overrides: object) -> Steering:
    values: dict[str, object] = {
        "shape": "amplitude_taper",
        "offset_taper": (0.0, 0.0, 0.0),
        "taper_positive": (-1.0, 0.0, 1.0),
        "taper_negative": (-1.0, 0.0, 1.0),
        "u_max": 0.3,
        "u_rate_max": 0.1,
        "u_accel_max": 0.2,
        "kp": 2.0,
        "ki": 0.2,
        "period": 1.0,
        "travel_angle": 0.25,
        "line_heading": -1.0,
    } | overrides
    return Steering.model_validate(values)


def _loop_block(**overrides: object) -> Steering:
    """A block for the kinematic robots below: proportional only, |u| ≤ 0.3, a fast input."""
    return _block(
        **({"kp": 1.0, "ki": 0.0, "u_max": 0.3, "u_rate_max": 1.0, "u_accel_max": 5.0} | overrides)
    )


def test_controller_averages_over_one_period() -> None:
    controller = HeadingController(kp=1.0, ki=0.0, u_max=1.0, period=1.0)
    dt = 0.1
    outputs = [controller.update(0.1 if k % 2 else -0.1, dt) for k in range(30)]
    assert max(abs(o) for o in outputs[10:]) <= 0.011  # a wobble averages out
    for _ in range(10):
        out = controller.update(0.2, dt)
    assert out == pytest.approx(0.2)


def test_controller_does_not_wind_up_against_its_limit() -> None:
    controller = HeadingController(kp=1.0, ki=1.0, u_max=0.1, period=0.1)
    for _ in range(1000):
        assert controller.update(1.0, 0.01) <= 0.1
    assert controller.integral < 0.1  # it stopped integrating once saturated
    # ...so it comes off the limit as soon as the averaged error turns (one period, 10 cycles)
    outputs = [controller.update(-0.5, 0.01) for _ in range(10)]
    assert outputs[-1] < 0.0


def test_steerer_steers_from_the_ramp_in_when_the_block_says_so() -> None:
    steerer = Steerer(_block(), dt=0.01, stale_cycles=5)
    steerer.hold_line(heading_at_arming=0.5)
    outputs = [steerer.update("RAMP_IN", True, lambda: 0.5)[0] for _ in range(100)]
    assert outputs[-1] < -0.05  # it started turning before RUNNING


def test_steerer_rests_in_the_ramp_in_steers_and_holds_in_the_ramp_out() -> None:
    steerer = Steerer(_block(steer_in_ramp_in=False), dt=0.01, stale_cycles=5)
    steerer.hold_line(heading_at_arming=0.5)
    assert steerer.reference == pytest.approx(-0.5)
    for _ in range(50):
        assert steerer.update("RAMP_IN", True, lambda: 0.5) == (0.0, 0.0)
    # heading 0.5 + α 0.25 against a reference of -0.5: the error is negative, u goes negative
    for _ in range(400):
        u, _ = steerer.update("RUNNING", True, lambda: 0.5)
    assert u == pytest.approx(-0.3, abs=1e-3)
    assert steerer.error == pytest.approx(-1.25)
    held = [steerer.update("RAMP_OUT", False, lambda: None)[0] for _ in range(100)]
    assert max(abs(h - u) for h in held) < 1e-3


def test_steerer_lets_go_within_the_rate_and_takes_over_again() -> None:
    events: list[str] = []
    steerer = Steerer(_block(), dt=0.01, stale_cycles=5, on_event=events.append)
    steerer.hold_line(0.0)
    for _ in range(400):
        u, _ = steerer.update("RUNNING", True, lambda: 2.0)
    assert u == pytest.approx(0.3, abs=1e-3) or u == pytest.approx(-0.3, abs=1e-3)
    start = u
    trace = [steerer.update("RUNNING", False, lambda: 2.0)[0] for _ in range(4)]
    assert all(abs(x - start) < 1e-3 for x in trace)  # held for the first missing cycles
    assert not steerer.let_go
    trace = [steerer.update("RUNNING", False, lambda: 2.0)[0] for _ in range(600)]
    assert steerer.let_go and "lets go" in events[0]
    assert abs(trace[-1]) < 1e-6  # shaped back to zero
    rates = [abs(b - a) / 0.01 for a, b in itertools.pairwise(trace)]
    assert max(rates) <= 0.1 + 1e-9
    steerer.update("RUNNING", True, lambda: 2.0)
    assert not steerer.let_go and "takes over" in events[-1]


def test_the_controller_updates_every_update_every_cycles_only() -> None:
    steerer = Steerer(_block(update_every=10), dt=0.01, stale_cycles=50)
    steerer.hold_line(0.0)
    asked: list[int] = []
    for k in range(100):
        steerer.update("RUNNING", True, lambda k=k: asked.append(k) or 0.3)  # type: ignore[func-returns-value]
    assert asked == list(range(0, 100, 10))


def test_turn_moves_the_reference() -> None:
    steerer = Steerer(_block(), dt=0.01, stale_cycles=5)
    with pytest.raises(RuntimeError):
        steerer.turn(0.1)
    steerer.hold_line(0.0, offset=0.2)
    steerer.turn(math.pi / 2)
    assert steerer.reference == pytest.approx(-1.0 + 0.2 + math.pi / 2)


def test_with_position_fixes_the_reference_turns_toward_the_line() -> None:
    events: list[str] = []
    steerer = Steerer(_block(), dt=0.01, stale_cycles=50, on_event=events.append)
    steerer.hold_line(heading_at_arming=math.pi / 2 + 1.0)  # the line along world +y... + 1 rad
    line = steerer.reference
    assert line is not None
    fixes = iter([(0.0, 0.0), (-3.0, 5.0)])  # the origin, then 3 m left of a line along +y
    steerer.update("RUNNING", True, lambda: line - 0.25, lambda: next(fixes))
    assert steerer.line_origin == (0.0, 0.0) and "follows the line" in events[-1]
    for _ in range(19):
        steerer.update("RUNNING", True, lambda: line - 0.25, lambda: (-3.0, 5.0))
    steerer.update("RUNNING", True, lambda: line - 0.25, lambda: next(fixes))
    # 3 m left of the line with a 3 m lookahead: the heading it holds turns 45° right.
    assert steerer.cross_track == pytest.approx(3.0 * math.cos(line - math.pi / 2), abs=1e-9)
    steerer.update("RUNNING", True, lambda: line - 0.25, lambda: None)
    for _ in range(20):
        steerer.update("RUNNING", True, lambda: line - 0.25, lambda: None)
    assert "heading only" in events[-1] and not steerer.following


def _calibrated(**overrides: object) -> Steering:
    points = tuple({"u": u, "turn_rate": 0.1 * u, "speed": 1.0 + u} for u in (-0.3, 0.0, 0.3))
    return _block(calibration=points, **overrides)


def test_calibrated_speed_interpolates_and_holds_beyond_the_points() -> None:
    block = _calibrated()
    assert calibrated_speed(block, 0.15) == pytest.approx(1.15)
    assert calibrated_speed(block, -0.6) == pytest.approx(0.7)
    assert calibrated_speed(block, 0.6) == pytest.approx(1.3)
    assert calibrated_speed(_block(), 0.0) is None


def test_dead_reckoning_sees_the_offset_a_heading_error_gathers() -> None:
    """Travelling 0.1 rad left of the line for 2 s at 1 m/s (u stays 0: kp = ki = 0) puts
    the dead-reckoned robot 2·sin(0.1) m left of it; the heading it holds turns right by
    atan(that / lookahead).  Without dead reckoning (the default) it holds the heading only."""
    events: list[str] = []
    block = _calibrated(dead_reckoning=True, kp=0.0, ki=0.0, lookahead=2.0)
    steerer = Steerer(block, dt=0.01, stale_cycles=50, on_event=events.append)
    steerer.hold_line(heading_at_arming=0.0)
    line = steerer.reference
    assert line is not None
    travelling = line + 0.1 - block.travel_angle  # chassis heading: travel 0.1 rad left
    steerer.update("RAMP_IN", True, lambda: travelling)
    assert steerer.position is None  # no reckoning before RUNNING
    for _ in range(200):
        steerer.update("RUNNING", True, lambda: travelling)
    assert "dead-reckoned" in events[-1] and steerer.reckoning
    # 10 updates of 0.2 s, the first at the origin's edge: 10 × 0.2 m along the heading.
    assert steerer.cross_track == pytest.approx(1.8 * math.sin(0.1), abs=1e-9)
    expected = line - math.atan(steerer.cross_track / 2.0) - travelling - block.travel_angle
    assert steerer.error == pytest.approx(expected, abs=1e-12)
    plain = Steerer(_calibrated(kp=0.0, ki=0.0), dt=0.01, stale_cycles=50)
    plain.hold_line(0.0)
    for _ in range(200):
        plain.update("RUNNING", True, lambda: travelling)
    assert plain.position is None and plain.error == pytest.approx(-0.1)


def _reckoning(stale_cycles: int) -> tuple[Steerer, float]:
    """A dead-reckoning steerer holding its line (u stays 0: kp = ki = 0), and the chassis
    heading that travels along that line."""
    block = _calibrated(dead_reckoning=True, kp=0.0, ki=0.0)
    steerer = Steerer(block, dt=0.01, stale_cycles=stale_cycles)
    steerer.hold_line(heading_at_arming=0.0)
    assert steerer.reference is not None
    return steerer, steerer.reference - block.travel_angle


def test_after_a_commanded_turn_the_line_starts_once_the_heading_has_settled() -> None:
    steerer, on_line = _reckoning(stale_cycles=50)
    for _ in range(40):
        steerer.update("RUNNING", True, lambda: on_line)
    steerer.turn(math.pi / 2)
    assert steerer.line_origin is None and steerer.settling
    for _ in range(60):  # still along the old heading: 90° off, no line yet
        steerer.update("RUNNING", True, lambda: on_line)
    assert steerer.line_origin is None
    assert steerer.reference is not None
    turned = steerer.reference - steerer.steering.travel_angle
    for _ in range(40):
        steerer.update("RUNNING", True, lambda: turned)
    assert not steerer.settling and steerer.line_origin is not None
    assert steerer.line_origin != (0.0, 0.0)  # where the robot was once it had turned
    assert abs(steerer.cross_track) < 1e-9  # travelling along the new line since


def test_dead_reckoning_covers_the_cycles_since_it_last_reckoned() -> None:
    """An update without a heading does not lose the distance travelled meanwhile, and the
    ramp-in's cycles are not reckoned at the RUNNING speed."""
    steerer, along = _reckoning(stale_cycles=500)
    for _ in range(100):
        steerer.update("RAMP_IN", True, lambda: along)
    steerer.update("RUNNING", True, lambda: along)  # reckoning starts: no step yet
    assert steerer.position == (0.0, 0.0)
    for k in range(1, 60):  # the update at cycle 20 has no heading
        steerer.update("RUNNING", True, lambda k=k: None if k == 20 else along)
    steerer.update("RUNNING", True, lambda: along)  # cycle 60: 0.6 s at 1 m/s since the start
    x, y = steerer.position or (math.nan, math.nan)
    assert math.hypot(x, y) == pytest.approx(0.6, abs=1e-12)


def test_reckoning_starts_where_the_ramp_in_left_the_robot_with_the_line_through_the_start() -> (
    None
):
    """With a ramp-in displacement (0.2 m along the chassis heading at arming, 0.7 m to its
    right) and that heading 0.5 rad, reckoning starts at the displacement turned by 0.5 rad,
    the line through where the robot armed; a heading lost and found again starts afresh from
    the origin (the robot is no longer where it armed)."""
    block = _calibrated(
        dead_reckoning=True, kp=0.0, ki=0.0, lookahead=2.0, ramp_in_displacement=(0.2, -0.7)
    )
    steerer = Steerer(block, dt=0.01, stale_cycles=50)
    steerer.hold_line(heading_at_arming=0.5)
    line = steerer.reference
    assert line is not None
    along = line - block.travel_angle  # travelling along the line's heading
    for _ in range(40):  # two controller updates in the ramp-in: no reckoning there
        steerer.update("RAMP_IN", True, lambda: along)
    assert steerer.position is None
    steerer.update("RUNNING", True, lambda: along)  # an update: reckoning starts
    c, s = math.cos(0.5), math.sin(0.5)
    start = (0.2 * c + 0.7 * s, 0.2 * s - 0.7 * c)
    assert steerer.position == pytest.approx(start, abs=1e-12)
    assert steerer.line_origin == (0.0, 0.0)
    # Travelling parallel to the line, the offset is the displacement's across it: it counts.
    expected = math.cos(line) * start[1] - math.sin(line) * start[0]
    assert steerer.cross_track == pytest.approx(expected, abs=1e-12)
    assert abs(steerer.cross_track) > 0.1  # not 0, as reckoning from RUNNING would have it
    for _ in range(60):  # no heading: steering lets go, and takes over afresh after
        steerer.update("RUNNING", False, lambda: None)
    assert steerer.let_go
    steerer.update("RUNNING", True, lambda: along)  # taken over afresh: an update at once
    assert steerer.position == (0.0, 0.0) and steerer.line_origin == (0.0, 0.0)
    assert abs(steerer.cross_track) < 1e-12  # a new line where the robot is, no displacement
    # A turn commanded before RUNNING: the robot still starts where the ramp-in left it, but
    # the new line starts once the turn has settled, not where the robot armed.
    turning = Steerer(block, dt=0.01, stale_cycles=50)
    turning.hold_line(heading_at_arming=0.5)
    turning.turn(math.pi / 2)
    for _ in range(40):
        turning.update("RAMP_IN", True, lambda: along)
    turning.update("RUNNING", True, lambda: along)  # 90° from the new line: still turning
    assert turning.position == pytest.approx(start, abs=1e-12)
    assert turning.line_origin is None and turning.settling


def _drive(steerer: Steerer, seconds: float, authority: float = 1.0) -> list[tuple[float, float]]:
    """A kinematic robot that travels 1 m/s along its heading of travel and turns
    ``authority``·u rad/s, steered with position fixes every cycle; returns its path."""
    travel = steerer.reference or 0.0
    x, y, path = 0.0, 0.0, []
    dt = steerer.dt
    for _ in range(round(seconds / dt)):
        heading = travel - steerer.steering.travel_angle
        u, _ = steerer.update("RUNNING", True, lambda h=heading: h, lambda p=(x, y): p)
        travel += authority * u * dt
        x, y = x + dt * math.cos(travel), y + dt * math.sin(travel)
        path.append((x, y))
    return path


def test_waypoints_are_steered_through_leg_by_leg() -> None:
    events: list[str] = []
    block = _loop_block(lookahead=2.0)
    steerer = Steerer(block, dt=0.01, stale_cycles=50, on_event=events.append)
    with pytest.raises(RuntimeError):
        steerer.follow_waypoints(((1.0, 0.0),))
    steerer.hold_line(heading_at_arming=0.3)  # the line, and so the route, turned 0.3 + (−1) rad
    with pytest.raises(ValueError, match="finite"):
        steerer.follow_waypoints(((math.nan, 0.0),))
    route = ((10.0, 0.0), (10.0, -10.0), (20.0, -10.0))
    steerer.follow_waypoints(route)
    path = _drive(steerer, 60.0)
    assert [(index, reached) for index, _, reached in steerer.route] == [
        (0, True),
        (1, True),
        (2, True),
    ], events
    assert all(closest <= 0.5 for _, closest, _ in steerer.route)
    assert "route done" in events[-1]
    line = -0.7  # the route's x axis in the positions' frame
    c, s = math.cos(line), math.sin(line)
    for x, y in route:  # the path itself comes within the reach of each waypoint
        wx, wy = c * x - s * y, s * x + c * y
        assert min(math.hypot(px - wx, py - wy) for px, py in path) <= 0.5


def test_a_waypoint_the_robot_cannot_turn_into_is_passed_with_its_closest_approach() -> None:
    events: list[str] = []
    block = _loop_block(lookahead=2.0)
    steerer = Steerer(block, dt=0.01, stale_cycles=50, on_event=events.append)
    steerer.hold_line(heading_at_arming=1.0)  # the line along the positions' x axis
    steerer.follow_waypoints(((5.0, 0.0), (5.5, 3.0)))  # a sharp corner for 0.3 rad/s at 1 m/s
    _drive(steerer, 30.0, authority=0.1)  # 0.03 rad/s: a 33 m turning radius
    index, closest, reached = steerer.route[1]
    assert index == 1 and not reached and closest > 0.5
    assert f"waypoint 2 of 2 passed, closest {closest:.2f} m" in events


def test_a_point_straight_ahead_is_aimed_at_without_a_turn() -> None:
    circles = TurnCircles(left=4.0, right=3.0)
    plan = plan_to_point(10.0, 0.0, circles)
    assert not plan.straight_first
    assert abs(plan.turn) < 1e-9
    assert plan.length == pytest.approx(10.0)


def test_a_point_on_the_turning_circle_is_reached_by_the_arc_alone() -> None:
    radius = 3.0
    plan = plan_to_point(radius, -radius, TurnCircles(left=math.inf, right=radius))
    assert (plan.side, plan.straight_first) == (-1, False)
    assert plan.turn == pytest.approx(math.pi / 2)
    assert plan.length == pytest.approx(math.pi / 2 * radius)


def test_a_point_inside_the_turning_circle_is_reached_by_going_straight_first() -> None:
    """The square's corner: 5 m to the right of a robot that turns right on 4 m, left on
    10 m: the short way is straight on, then most of a circle to the right."""
    circles = TurnCircles(left=10.0, right=4.0)
    plan = plan_to_point(0.0, -5.0, circles)
    assert (plan.side, plan.straight_first) == (-1, True)
    ahead = math.sqrt(4.0**2 - 1.0**2)  # where the point lies on the right circle
    arc = 2.0 * math.pi - (math.pi / 2 + math.atan2(1.0, ahead))
    assert plan.length == pytest.approx(ahead + 4.0 * arc)
    mirrored = plan_to_point(0.0, 5.0, TurnCircles(left=4.0, right=10.0))
    assert (mirrored.side, mirrored.straight_first) == (1, True)
    assert mirrored.length == pytest.approx(plan.length)


def test_a_plan_keeps_its_way_unless_the_other_is_clearly_shorter() -> None:
    circles = TurnCircles(left=3.0, right=3.0)
    behind = plan_to_point(-6.0, 0.01, circles)  # right behind: either way is a half loop
    assert plan_to_point(-6.0, 0.01, circles, keep=-behind.side).side == -behind.side
    assert plan_to_point(-6.0, 5.0, circles, keep=-1).side == 1  # far to the left


def test_turn_circles_come_from_the_calibration() -> None:
    points = (
        {"u": -0.3, "turn_rate": -0.2, "speed": 0.6},
        {"u": 0.0, "turn_rate": 0.0, "speed": 1.0},
        {"u": 0.3, "turn_rate": 0.1, "speed": 0.9},
    )
    circles = TurnCircles.of(_block(calibration=points))
    assert circles is not None
    assert circles.right == pytest.approx(TURN_MARGIN * 0.6 / 0.2)
    assert circles.left == pytest.approx(TURN_MARGIN * 0.9 / 0.1)
    assert TurnCircles.of(_block()) is None


def test_with_a_calibration_corners_tighter_than_the_turn_are_looped_to() -> None:
    """The same corner the uncalibrated law passes: planned on the calibration's turning
    circles, the robot goes straight on, loops round and comes within the reach of every
    waypoint of a square smaller than its turn."""
    events: list[str] = []
    calibration = (  # 1 m/s, 0.3 rad/s at |u| = 0.3: the kinematic robot below
        {"u": -0.3, "turn_rate": -0.3, "speed": 1.0},
        {"u": 0.0, "turn_rate": 0.0, "speed": 1.0},
        {"u": 0.3, "turn_rate": 0.3, "speed": 1.0},
    )
    block = _loop_block(calibration=calibration)
    steerer = Steerer(block, dt=0.01, stale_cycles=50, on_event=events.append)
    steerer.hold_line(heading_at_arming=1.0)  # the line along the positions' x axis
    route = ((3.0, 0.0), (3.0, -3.0), (0.0, -3.0), (0.0, 0.0))  # 3 m sides, a 3.3 m turn
    steerer.follow_waypoints(route)
    path = _drive(steerer, 120.0)
    assert [(index, reached) for index, _, reached in steerer.route] == [
        (0, True),
        (1, True),
        (2, True),
        (3, True),
    ], events
    assert any("straight on first, then turning right" in event for event in events), events
    for x, y in route:
        assert min(math.hypot(px - x, py - y) for px, py in path) <= 0.5


def _drive_off_angle(steerer: Steerer, seconds: float, true_angle: float) -> list[float]:
    """The kinematic robot of ``_drive`` whose travel is at ``true_angle`` from its chassis
    heading (the calibration says otherwise), line following on fixes; cross-track per cycle."""
    travel = steerer.reference or 0.0
    x, y, offsets = 0.0, 0.0, []
    dt = steerer.dt
    for _ in range(round(seconds / dt)):
        heading = travel - true_angle
        u, _ = steerer.update("RUNNING", True, lambda h=heading: h, lambda p=(x, y): p)
        travel += u * dt
        x, y = x + dt * math.cos(travel), y + dt * math.sin(travel)
        offsets.append(y)  # the line: the positions' x axis
    return offsets


@pytest.mark.parametrize("learn", [False, True])
def test_a_travel_angle_the_world_moved_is_learnt_from_fixes(learn: bool) -> None:
    """A world the model does not know turns the direction of travel 3° from the calibration's.
    Held on the calibration's angle, line following settles 3 m · tan 3° off the line; learnt
    from the fixes, the estimate comes to the true angle and the robot onto the line."""
    events: list[str] = []
    block = _loop_block(period=1.1, travel_from_fixes=learn)
    steerer = Steerer(block, dt=0.01, stale_cycles=50, on_event=events.append)
    steerer.hold_line(heading_at_arming=1.0)  # the line along the positions' x axis
    true_angle = block.travel_angle + math.radians(3.0)
    offsets = _drive_off_angle(steerer, 60.0, true_angle)
    settled = max(abs(y) for y in offsets[-1000:])  # the last 10 s
    if learn:
        assert steerer.travel_angle == pytest.approx(true_angle, abs=math.radians(0.3))
        assert settled < 0.03
        assert any("travel angle learnt from fixes" in event for event in events), events
    else:
        assert steerer.travel_angle == block.travel_angle
        assert settled == pytest.approx(3.0 * math.tan(math.radians(3.0)), rel=0.2)


def test_choose_start_runs_the_start_nearest_its_line() -> None:
    """Each start's predicted error when RUNNING begins is its start_error plus the line's
    offset: the committed EELS pair (−4.9° and +8.6°) swaps where they are equally far."""
    pair = [math.radians(-4.9), math.radians(8.6)]
    assert choose_start(pair, math.radians(15.0)) == 0  # +10.1° against +23.6°
    assert choose_start(pair, math.radians(-15.0)) == 1  # −19.9° against −6.4°
    assert choose_start(pair, math.radians(-1.0)) == 0  # −5.9° against +7.6°
    assert choose_start(pair, math.radians(-2.0)) == 1  # −6.9° against +6.6°
    assert choose_start([0.1, -0.1], 0.0) == 0  # a tie: the first, the gait itself
    assert choose_start([0.3], -2.0) == 0
    # Wrapped: an error of 350° is one of −10°.
    assert choose_start([math.radians(20.0), math.radians(350.0)], 0.0) == 1
    with pytest.raises(ValueError, match="at least one start"):
        choose_start([], 0.0)


_FLAT_CALIBRATION = (
    {"u": -0.3, "turn_rate": -0.3, "speed": 1.0},
    {"u": 0.0, "turn_rate": 0.0, "speed": 1.0},
    {"u": 0.3, "turn_rate": 0.3, "speed": 1.0},
)


def test_fixes_pull_the_reckoned_position_with_the_time_constant() -> None:
    """With ``fix_time_constant`` τ a fix in RUNNING moves the position steered on from where
    it is reckoned to be by 1 − exp(−elapsed / τ) of the way to the fix; in the ramp-in (no
    calibrated motion there) and with τ = 0, the fix is the position."""
    tau = 2.0
    block = _block(
        calibration=_FLAT_CALIBRATION, dead_reckoning=True, fix_time_constant=tau, kp=0.0, ki=0.0
    )
    steerer = Steerer(block, dt=0.01, stale_cycles=50)
    steerer.hold_line(heading_at_arming=0.0)
    chassis = -block.travel_angle  # travelling along the positions' x axis
    steerer.update("RAMP_IN", True, lambda: chassis, lambda: (0.3, 0.4))
    assert steerer.position == (0.3, 0.4)  # the ramp-in takes its fixes as they are
    for _ in range(block.update_every - 1):  # the cycles to the next update, fixes unasked
        steerer.update("RUNNING", True, lambda: chassis, lambda: None)
    elapsed = (block.update_every - 1) * 0.01  # the RUNNING cycles since the last position
    steerer.update("RUNNING", True, lambda: chassis, lambda: (1.0, 1.0))
    reckoned = (0.3 + 1.0 * elapsed, 0.4)  # 1 m/s along x since the last position
    gain = 1.0 - math.exp(-elapsed / tau)
    assert steerer.position == pytest.approx(
        (reckoned[0] + gain * (1.0 - reckoned[0]), reckoned[1] + gain * (1.0 - reckoned[1])),
        abs=1e-12,
    )
    raw = Steerer(block.model_copy(update={"fix_time_constant": 0.0}), dt=0.01, stale_cycles=50)
    raw.hold_line(heading_at_arming=0.0)
    raw.update("RUNNING", True, lambda: chassis, lambda: (1.0, 1.0))
    assert raw.position == (1.0, 1.0)
    # While waypoints remain they are reached and planned on the fixes as they are.
    routed = Steerer(block, dt=0.01, stale_cycles=50)
    routed.hold_line(heading_at_arming=0.0)
    routed.follow_waypoints(((5.0, 0.0),))
    for k in range(2 * block.update_every + 1):
        routed.update("RUNNING", True, lambda: chassis, lambda k=k: (0.01 * k, 0.3))
    assert routed.position == (0.01 * 2 * block.update_every, 0.3)


def test_after_a_lost_heading_the_first_fix_is_taken_as_it_is() -> None:
    """Without a heading nothing is reckoned, so the blend has no position to carry on: the
    first fix once steering takes over again is the position, not a pull toward it."""
    block = _block(calibration=_FLAT_CALIBRATION, dead_reckoning=True, fix_time_constant=2.0)
    steerer = Steerer(block, dt=0.01, stale_cycles=5)
    steerer.hold_line(heading_at_arming=0.0)
    chassis = -block.travel_angle
    for k in range(3 * block.update_every):
        steerer.update("RUNNING", True, lambda: chassis, lambda k=k: (0.01 * k, 0.0))
    assert steerer.following
    for _ in range(50):  # the IMU silent: steering lets go
        steerer.update("RUNNING", False, lambda: chassis, lambda: (9.0, 9.0))
    assert steerer.let_go
    steerer.update("RUNNING", True, lambda: chassis, lambda: (5.0, 1.0))
    assert not steerer.let_go and steerer.position == (5.0, 1.0)


def test_a_fix_time_constant_without_a_reckoning_to_correct_is_refused() -> None:
    with pytest.raises(ValueError, match="needs dead_reckoning and a calibration"):
        _block(calibration=_FLAT_CALIBRATION, dead_reckoning=False, fix_time_constant=2.0)
    with pytest.raises(ValueError, match="needs dead_reckoning and a calibration"):
        _block(dead_reckoning=True, fix_time_constant=2.0)
    with pytest.raises(ValueError, match="greater than or equal to 0"):
        _block(calibration=_FLAT_CALIBRATION, dead_reckoning=True, fix_time_constant=-1.0)
    assert _block(dead_reckoning=False).fix_time_constant == 0.0  # files written before it


def _drive_lagging(steerer: Steerer, lag: float, noise: float) -> list[float]:
    """60 s of a kinematic robot (1 m/s, turning u rad/s) that starts 0.3 rad off its line and
    whose direction of travel follows its heading with a first-order lag of ``lag`` s (a real
    path answers a heading change late), on fixes every cycle with ``noise`` m of Gaussian
    error; its offset from the line per cycle."""
    rng = np.random.default_rng(0)
    alpha = steerer.steering.travel_angle
    heading = (steerer.reference or 0.0) - alpha + 0.3
    travel, x, y, dt, offsets = heading + alpha, 0.0, 0.0, steerer.dt, []
    for _ in range(round(60.0 / dt)):
        fix = (x + noise * rng.standard_normal(), y + noise * rng.standard_normal())
        u, _ = steerer.update("RUNNING", True, lambda h=heading: h, lambda p=fix: p)
        heading += u * dt
        travel += (heading + alpha - travel) * dt / lag
        x, y = x + dt * math.cos(travel), y + dt * math.sin(travel)
        offsets.append(y)  # the line: the positions' x axis
    return offsets


def test_blended_fixes_damp_a_path_that_answers_late() -> None:
    """The physics finding (docs/results.md, twelfth session) in a kinematic model: on a path
    whose travel lags its heading by 1 s, line following on the raw fixes overshoots the line
    after turning onto it; with the fixes blended into the reckoned position over 2 s it
    overshoots less than half as far, and the fixes' noise moves it less once settled."""
    results = {}
    for tau in (0.0, 2.0):
        block = _loop_block(
            lookahead=2.0,
            calibration=_FLAT_CALIBRATION,
            dead_reckoning=True,
            fix_time_constant=tau,
        )
        steerer = Steerer(block, dt=0.01, stale_cycles=50)
        steerer.hold_line(heading_at_arming=1.0)
        offsets = _drive_lagging(steerer, lag=1.0, noise=0.05)
        results[tau] = (-min(offsets), max(abs(y) for y in offsets[-2000:]))
    (raw_overshoot, raw_settled), (blended_overshoot, blended_settled) = results[0.0], results[2.0]
    assert raw_overshoot > 0.1  # the swing the raw loop makes
    assert blended_overshoot < 0.5 * raw_overshoot, results
    assert blended_settled < raw_settled, results
