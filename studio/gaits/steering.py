"""Giving a gait a steering block and calibrating it (``snakegait-studio steer``); a run of it
steered against a line is ``studio.sim.line.run_on_line``.

A steering block (gait schema v2, ``shared.steering``) is made in four steps by
:func:`add_steering`:

1. **the shape**: ``offset`` (the default): the bends' offsets moved by u rad times a taper
   linear from −1 at the head to +1 at the tail (the body bent into an S about the gait), a
   biased gait that turns; or an amplitude taper on the bends, linear from −1 at the head to
   +1 at the tail (``symmetric``), or its shrink-only half (``shrink``: for u > 0 the head's
   bends shrink, for u < 0 the tail's, so no joint ever swings wider than the gait);
2. **headroom**: the proved bounds of the steered set-points (``shared.steering.steered_bounds``)
   must fit the robot's rate limit; where they do not, the gait's frequencies are scaled down by
   the smallest factor that makes them fit (the gait runs that much slower; the CLI says so);
3. **calibration**: constant-u replays over [−u_max, u_max] measure the turn rate of the
   chassis heading and the speed for each u, and the travel angle (direction of travel less the
   chassis heading) at u = 0; if u > 0 turns the robot clockwise the tapers are mirrored, so
   that a positive u always turns it counter-clockwise; a turn rate that is not monotone in u
   is refused (measured: the shrink taper on ``gaits/eels-learned-fourier-k4h.json`` turns
   +0.26, +0.20, −0.25, +0.30, +0.59 °/s for u = −0.3 … 0.3, the symmetric one −0.45 … +0.35),
   and so is one of the same sign at both ends of the range, which no u can hold on a heading
   (measured: the mirror image of the rate feed-forward K = 2 fit of ``zoo/eels-smooth``,
   −15.7 … −0.04 °/s for u = −0.15 … 0.15);
4. **gains**: proportional gain for a closed-loop time constant of ``settle_periods`` (1.5) gait
   periods from the calibrated slope (rad/s per unit u), an integral for the drift at u = 0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.gaiteval import coefficients, common_period, gait_bounds
from shared.gaitfile import (
    FourierComponent,
    FourierForm,
    FourierJoint,
    GaitFile,
    SerpentoidForm,
    Steering,
    TurnPoint,
)
from shared.robot import RobotDescription
from shared.steering import steered_bounds, symmetric_bend_taper, wrap_angle
from studio.errors import StudioError
from studio.sim.physics import SnakePhysics
from studio.sim.replay import (
    LINE_YAW_OFFSET,
    Replay,
    SteeringRun,
    replay_gait,
)

FloatArray = npt.NDArray[np.float64]
Shape = Literal["offset", "shrink", "symmetric"]
CALIBRATION_POINTS = 5
# (u_max, u_rate_max 1/s, u_accel_max 1/s²) per shape.  Offsets are in rad: ±0.1 rad at the
# ends of the offset taper turns the searched EELS formula −4.97 … +3.44 °/s (drift −0.48) at
# 0.84–0.92 m/s (the offsets in the formula from the start), where the amplitude tapers at ±0.3
# reach −1.69 … +0.51 (measured, docs/results.md "Steering").
SHAPE_LIMITS: dict[str, tuple[float, float, float]] = {
    "offset": (0.15, 0.3, 0.6),
    "shrink": (0.3, 0.05, 0.1),
    "symmetric": (0.3, 0.05, 0.1),
}
HEADROOM = 0.995  # the steered rate bound is fitted to this share of the rate limit
# s the fixes correct the dead-reckoned position with (``Steering.fix_time_constant``): on the
# searched EELS pair, line following within 0.25 m in 39 of 50 unknown worlds at 2 s against
# 32 of 50 on the raw fixes (1 s: 37, 4 s: 36; docs/results.md, twelfth session).
FIX_TIME_CONSTANT = 2.0


def _circular_mean(angles: FloatArray) -> float:
    return math.atan2(float(np.sin(angles).mean()), float(np.cos(angles).mean()))


def tapers(
    kinds: tuple[str, ...],
    shape: Shape,
    bends: tuple[bool, ...] | None = None,
    values: Sequence[float] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(offset_taper, taper_positive, taper_negative) per joint for ``shape``, over the bends
    ``bends`` selects (default: every bend), from a taper along them: ``values``, one per chosen
    bend from the head to the tail, each within ±1 (the u_max they reach, as the default's ends
    do), or by default linear from −1 at the head to +1 at the tail.  Raises StudioError when
    ``values`` does not fit the chosen bends."""
    zeros = np.zeros(len(kinds))
    chosen = tuple(
        "bend" if kind == "bend" and (bends is None or bends[j]) else "other"
        for j, kind in enumerate(kinds)
    )
    if values is None:
        s = symmetric_bend_taper(chosen)
    else:
        steered = [j for j, kind in enumerate(chosen) if kind == "bend"]
        if len(values) != len(steered):
            raise StudioError(
                f"the taper has {len(values)} values for {len(steered)} steered bends (one per "
                "bend from the head to the tail)"
            )
        if not all(math.isfinite(v) and abs(v) <= 1.0 for v in values):
            raise StudioError(f"taper values must be finite and within ±1, got {list(values)}")
        s = zeros.copy()
        s[steered] = values
    if shape == "offset":
        return s, zeros, zeros
    if shape == "symmetric":
        return zeros, s, s
    return zeros, np.minimum(s, 0.0), np.maximum(s, 0.0)


def gait_period(gait: GaitFile) -> float:
    """s: the gait's exact period, or that of its slowest moving sine."""
    c = coefficients(gait)
    period = common_period(c)
    if period is not None:
        return period
    moving = c.frequency_hz[(c.amplitude > 0) & (c.frequency_hz > 0)]
    if moving.size == 0:
        raise StudioError(f"gait {gait.gait_id} does not move: nothing to steer")
    return float(1.0 / moving.min())


def time_scaled(gait: GaitFile, factor: float) -> GaitFile:
    """The gait with every frequency × ``factor`` (a slower gait for factor < 1)."""
    form = gait.form
    if isinstance(form, SerpentoidForm):
        new_form: FourierForm | SerpentoidForm = form.model_copy(
            update={"omega_t": form.omega_t * factor}
        )
    else:
        new_form = FourierForm(
            kind="fourier",
            joints=tuple(
                FourierJoint(
                    joint=j.joint,
                    offset=j.offset,
                    components=tuple(
                        FourierComponent(
                            amplitude=k.amplitude,
                            frequency_hz=k.frequency_hz * factor,
                            phase=k.phase,
                        )
                        for k in j.components
                    ),
                )
                for j in form.joints
            ),
        )
    return gait.model_copy(update={"form": new_form, "certificate": None})


def headroom_factor(gait: GaitFile, robot: RobotDescription, block: Steering) -> float:
    """The largest factor ≤ 1 on the gait's frequencies that fits its steered rate bound
    into :data:`HEADROOM` of every joint's rate limit.  Raises StudioError when none does."""
    c = coefficients(gait)
    dt = 1.0 / robot.control.command_rate_hz
    limit = HEADROOM * robot.velocity_limits()
    factor = 1.0
    for _ in range(50):  # the rate bound is linear in the factor but for the input's term
        scaled = steered_bounds(
            gait_bounds(coefficients(time_scaled(gait, factor))), c.offset, block, dt
        )
        worst = float(np.max(scaled.max_abs_velocity / limit))
        if worst <= 1.0:
            return factor
        factor *= 1.0 / worst if worst < 1.5 else 0.7
    raise StudioError(
        f"gait {gait.gait_id}: no time scale fits its steered rate bound; lower u_rate_max"
    )


@dataclass(frozen=True)
class Calibration:
    points: tuple[TurnPoint, ...]
    travel_angle: float  # rad
    line_heading: float  # rad, the nominal line from the chassis heading at arming
    slope: float  # rad/s of turn per unit u, least squares over the points
    # m, at u = 0: the chassis origin at RUNNING less that at arming, in the frame of the
    # chassis heading at arming (x along it, y to its left): the block's ramp_in_displacement.
    ramp_in_displacement: tuple[float, float] = (0.0, 0.0)


def _heading_track(replay: Replay, headings: list[float]) -> tuple[FloatArray, FloatArray]:
    running = replay.phase == "RUNNING"
    return replay.time[running], np.unwrap(np.array(headings)[running])


def _constant(value: float) -> Callable[[float], float]:
    return lambda t: value


def calibrate(
    gait: GaitFile, robot: RobotDescription, block: Steering, duration: float = 20.0
) -> Calibration:
    """Constant-u replays (:data:`CALIBRATION_POINTS` over [−u_max, u_max]) of ``gait`` with
    ``block``: turn rate and speed per u, the travel angle at u = 0."""
    imu = robot.imu
    if imu is None:
        raise StudioError(f"robot {robot.name} names no IMU: it cannot steer")
    from onboard.heading import ChassisHeading  # noqa: PLC0415 - beside its only use

    chassis = ChassisHeading(robot)
    points: list[TurnPoint] = []
    travel = math.nan
    line_heading = math.nan
    displacement = (0.0, 0.0)
    for u in np.linspace(-block.u_max, block.u_max, CALIBRATION_POINTS):
        headings: list[float] = []

        def record(physics: SnakePhysics, out: list[float] = headings) -> None:
            out.append(chassis(physics.joint_positions(), physics.link_attitudes()[imu.link]))

        request = float(u)
        replay = replay_gait(
            gait,
            robot,
            duration=duration,
            observer=record,
            steering=SteeringRun(request=_constant(request), block=block),
        )
        if replay.diverged:
            raise StudioError(f"calibration at u = {u:+.3f}: {replay.diverged}")
        t, heading = _heading_track(replay, headings)
        rate = float(np.polyfit(t, heading, 1)[0])
        running = replay.phase == "RUNNING"
        origins = replay.chassis_origin[running]
        step = origins[-1, :2] - origins[0, :2]
        speed = float(np.hypot(*step) / (t[-1] - t[0]))
        points.append(TurnPoint(u=request, turn_rate=rate, speed=speed))
        if abs(request) < 1e-12:
            travel = wrap_angle(
                math.atan2(float(step[1]), float(step[0]))
                - _circular_mean(np.array(headings)[running])
            )
            line_heading = wrap_angle(LINE_YAW_OFFSET - headings[0])
            moved = (
                replay.chassis_origin[int(np.argmax(running)), :2] - replay.chassis_origin[0, :2]
            )
            c, s = math.cos(headings[0]), math.sin(headings[0])
            displacement = (
                float(c * moved[0] + s * moved[1]),
                float(-s * moved[0] + c * moved[1]),
            )
    us = np.array([p.u for p in points])
    rates = np.array([p.turn_rate for p in points])
    slope = float(np.polyfit(us, rates, 1)[0])
    return Calibration(tuple(points), travel, line_heading, slope, displacement)


def start_error(gait: GaitFile, robot: RobotDescription, block: Steering) -> float:
    """rad: the heading error the controller sees when RUNNING begins, ``gait`` steered by
    ``block`` on its own line (nominal model, exact heading): the block's ``start_error``, by
    which the executor chooses among starts (``onboard.steering.choose_start``)."""
    replay = replay_gait(gait, robot, duration=block.period, steering=SteeringRun(block=block))
    if replay.diverged:
        raise StudioError(f"gait {gait.gait_id}: its steered start diverged: {replay.diverged}")
    running = np.flatnonzero(replay.phase == "RUNNING")
    error = math.nan
    if running.size and replay.heading_error is not None:
        error = float(replay.heading_error[running[0]])
    if not math.isfinite(error):
        raise StudioError(f"gait {gait.gait_id}: no heading error when RUNNING began")
    return wrap_angle(error)


def add_steering(
    gait: GaitFile,
    robot: RobotDescription,
    shape: Shape = "offset",
    u_max: float | None = None,
    u_rate_max: float | None = None,
    u_accel_max: float | None = None,
    settle_periods: float = 1.5,
    duration: float = 20.0,
    required: bool = False,
    steer_in_ramp_in: bool = True,
    axis: Literal["y", "z"] | None = None,
    dead_reckoning: bool = True,
    travel_from_fixes: bool = True,
    taper: Sequence[float] | None = None,
    fix_time_constant: float | None = None,
) -> tuple[GaitFile, Calibration, float]:
    """``gait`` with a calibrated steering block (module docstring), uncertified, as schema 2;
    returns it, its calibration and the time-scale factor applied for headroom.  The limits
    default to the shape's (:data:`SHAPE_LIMITS`); ``axis`` tapers only the bends about that
    axis of their link (SEELS: ``z``, its yaw joints; default every bend).  ``dead_reckoning``:
    without position fixes the executor holds the line on a dead-reckoned cross-track, not
    only its heading (``onboard.steering``); ``travel_from_fixes``: with fixes it learns the
    travel angle from them (default on: with the blend below, the searched EELS pair keeps
    0.25 m in 42 of 50 unknown worlds, 39 without); ``fix_time_constant``: s the fixes
    correct the dead-reckoned position with (default :data:`FIX_TIME_CONSTANT` with dead
    reckoning, else 0: each fix as it is); ``taper``: the shape's taper along the steered
    bends, head to tail (:func:`tapers`; default linear).  A block whose turn falls with u is
    mirrored (u → −u: the offset taper negated, the amplitude tapers' signs swapped), so that
    u > 0 always turns counter-clockwise."""
    if fix_time_constant is None:
        fix_time_constant = FIX_TIME_CONSTANT if dead_reckoning else 0.0
    if not (math.isfinite(fix_time_constant) and fix_time_constant >= 0):
        raise StudioError(f"fix time constant must be ≥ 0 s, got {fix_time_constant}")
    if fix_time_constant > 0 and not dead_reckoning:
        raise StudioError(
            "a fix time constant needs dead reckoning: the fixes correct the reckoned position"
        )
    defaults = SHAPE_LIMITS[shape]
    u_max = defaults[0] if u_max is None else u_max
    u_rate_max = defaults[1] if u_rate_max is None else u_rate_max
    u_accel_max = defaults[2] if u_accel_max is None else u_accel_max
    if robot.imu is None:
        raise StudioError(f"robot {robot.name} names no IMU: a steered gait could not run")
    kinds = tuple(j.kind for j in robot.joints)
    selected = None
    if axis is not None:
        want = {"y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[axis]
        selected = tuple(j.axis == want for j in robot.joints)
        if not any(selected):
            raise StudioError(f"robot {robot.name} has no bend about {axis} to steer with")
    offsets, positive, negative = tapers(kinds, shape, selected, taper)
    if not (np.any(offsets) or np.any(positive) or np.any(negative)):
        raise StudioError(f"robot {robot.name} has too few bends for the {shape} shape")
    block = Steering(
        shape="bend_offset" if shape == "offset" else "amplitude_taper",
        offset_taper=tuple(float(x) for x in offsets),
        taper_positive=tuple(float(x) for x in positive),
        taper_negative=tuple(float(x) for x in negative),
        u_max=u_max,
        u_rate_max=u_rate_max,
        u_accel_max=u_accel_max,
        kp=0.0,
        ki=0.0,
        period=1.0,
        travel_angle=0.0,
        line_heading=0.0,
        required=required,
        steer_in_ramp_in=steer_in_ramp_in,
        dead_reckoning=dead_reckoning,
        travel_from_fixes=travel_from_fixes,
    )
    factor = headroom_factor(gait, robot, block)
    base = time_scaled(gait, factor) if factor < 1.0 else gait
    calibration = calibrate(base, robot, block, duration)
    if calibration.slope < 0:  # mirror, so that u > 0 turns counter-clockwise
        block = block.model_copy(
            update={
                "offset_taper": tuple(-x for x in block.offset_taper),
                "taper_positive": tuple(-x for x in block.taper_negative),
                "taper_negative": tuple(-x for x in block.taper_positive),
            }
        )
        calibration = Calibration(
            tuple(
                TurnPoint(u=-p.u, turn_rate=p.turn_rate, speed=p.speed)
                for p in reversed(calibration.points)
            ),
            calibration.travel_angle,
            calibration.line_heading,
            -calibration.slope,
            calibration.ramp_in_displacement,
        )
    rates = [p.turn_rate for p in calibration.points]
    table = ", ".join(f"{math.degrees(rate):+.2f}" for rate in rates)
    if any(b <= a for a, b in itertools.pairwise(rates)):
        raise StudioError(
            f"gait {gait.gait_id}: with the {shape} taper its turn rate is not monotone in u "
            f"({table} °/s for u = {-u_max:g} … {u_max:g}), so no controller can lean on it; "
            "try the other --shape or a smaller --u-max"
        )
    if not rates[0] < 0.0 < rates[-1]:
        raise StudioError(
            f"gait {gait.gait_id}: with the {shape} taper every admissible u turns it the same "
            f"way ({table} °/s for u = {-u_max:g} … {u_max:g}), so it cannot hold a heading; "
            "try a larger --u-max, the other --shape, or another --taper"
        )
    period = gait_period(base)
    tau = settle_periods * period
    kp = 1.0 / (calibration.slope * tau)
    block = block.model_copy(
        update={
            "kp": kp,
            "ki": kp / (3.0 * tau),
            "period": period,
            "travel_angle": calibration.travel_angle,
            "line_heading": calibration.line_heading,
            "ramp_in_displacement": calibration.ramp_in_displacement,
            "calibration": calibration.points,
            "fix_time_constant": fix_time_constant,
        }
    )
    block = block.model_copy(update={"start_error": start_error(base, robot, block)})
    steered = base.model_copy(
        update={
            "schema_version": 2,
            "gait_id": f"{gait.gait_id}-steer"[:64],
            "steering": block,
            "certificate": None,
        }
    )
    return GaitFile.model_validate(steered.model_dump()), calibration, factor
