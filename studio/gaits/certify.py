"""Certification: prove a gait safe for a robot, or refuse it with the reasons.

Checks, each stored in the certificate with its value, limit and margin:

1. **Proved bounds** (``shared.gaiteval.gait_bounds``, true for every t), per joint: the
   analytic ones (``[β − Σ|A|, β + Σ|A|]``, ``Σ|A|·2πf``, ``Σ|A|(2πf)²``), tightened for a gait
   with an exact period by sampling one period and adding the next derivative's bound × h/2:
   * position: the range inside the robot's limits less ``position_margin``; a
     twist joint inside ±(2π − ``twist_margin``), so windup is impossible by construction;
   * velocity: within the set-point rate limit;
   * acceleration: within what the PD can impose on the smallest inertia it drives
     — one link about the joint plus the rotor, ``I = m(L/2)² + m(3r² + L²)/12 + armature`` — with
     at most half the executor's tracking-error limit ``e`` of position error and within the
     torque limit: ``a_max = min(kp · e/2, τ_max) / I``.  This only refuses motions no PD could
     follow;
     the replay below measures the real tracking error.
2. **Dense sampling** at 1 kHz over the whole duration (or 60 s when periodic): the sampled
   maxima never exceed the proved bounds (a check of the arithmetic, not of the robot).
3. **Closed-loop replay** in MuJoCo with the executor's schedule and the onboard guards
   (``studio.sim.replay``): no divergence, **zero guard clamps** (a gait that only passes because
   the guards clamp it is not certified), the tracking error the executor's own guard watches
   (held for its cycle count) within 80 % of the executor's fault limit, the measured twist
   within the windup margin.  Distance, speed, lateral divergence, peak torque,
   tracking error and clamps are stored as the certificate's replay metrics.
4. **Steering** (a gait with a steering block, schema v2): the bounds of 1 are those of every
   admissible steering input (``shared.steering.envelope_bounds``: |u| ≤ u_max, |u̇|, |ü|
   bounded), the replay of 3 is steered closed-loop on the gait's line, and the replay checks
   run again under the worst patterns (:func:`worst_patterns`: full authority either way, and
   reversing as fast as the limits allow).
5. **Stops** (:func:`stop_checks`): the executor ramps out from wherever a stop finds the run
   (``snakegait-onboard`` on SIGTERM or a stop command: RAMP_OUT at the next cycle), not only at
   the span's end, and how well a ramp-out tracks depends on the state the run has reached
   (a SEELS formula at its rate limit, stopped at 20 random instants: sustained tracking
   0.25–0.60 rad, past 0.40 in 5, past the 0.50 fault in 3; ``benchmarks/stop_anywhere.py``).
   So the replay checks of 3 run again on runs stopped at :data:`STOPS` instants spread over
   the span, and at the first cycle of RUNNING (a stop during the ramp-in takes effect there),
   steered as 3 when the gait steers.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shared import __version__
from shared.errors import SnakegaitError
from shared.gaiteval import accelerations, coefficients, evaluate, gait_bounds
from shared.gaitfile import (
    Certificate,
    CheckResult,
    GaitFile,
    JointBounds,
    ReplayMetrics,
    Steering,
    check_gait_for_robot,
    dump_gait,
    parse_gait,
)
from shared.robot import RobotDescription, description_hash
from shared.steering import envelope_bounds
from studio.sim.replay import DEFAULT_DURATION, Replay, SteeringRun, replay_gait

SAMPLE_RATE_HZ = 1000.0
TRACKING_SHARE = 0.8  # of the executor's tracking-error fault limit a replay may use
PERIODIC_SAMPLE_SPAN = 60.0  # s
_SLACK = 1e-9
STOPS = 6  # instants within the span at which certification also stops the run (check 5)
STOP_PREFIX = "stop at "  # a stopped run's checks are named "stop at T s:<the replay check>"


class CertificationError(SnakegaitError, ValueError):
    """Certification cannot be asked this way (not a refusal of the gait: that is a result)."""


@dataclass(frozen=True)
class Certification:
    gait: GaitFile  # certified when ``passed``, else the input unchanged
    checks: tuple[CheckResult, ...]
    replay: Replay | None
    metrics: ReplayMetrics | None

    @property
    def passed(self) -> bool:
        return self.metrics is not None and all(c.passed for c in self.checks)

    @property
    def reasons(self) -> list[str]:
        return [f"{c.name}: {c.detail}" for c in self.checks if not c.passed]


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def acceleration_limits(robot: RobotDescription) -> np.ndarray:
    """Per joint, the largest |φ̈| the certification accepts, rad/s² (see module text)."""
    links, physics = robot.links, robot.physics
    inertia = (
        links.mass * (links.length / 2) ** 2
        + links.mass * (3 * links.radius**2 + links.length**2) / 12
        + physics.joint_armature
    )
    error = robot.safety.tracking_error_limit / 2
    torque = np.minimum(robot.control.kp * error, robot.torque_limits())
    return np.asarray(torque / inertia, dtype=np.float64)


def _within(value: float, limit: float) -> bool:
    """A check's verdict: ``value`` finite and at most ``limit`` (and the float slack)."""
    return bool(np.isfinite(value) and value <= limit + _SLACK)


def _check(
    name: str, value: float, limit: float, margin: float, unit: str, detail: str
) -> CheckResult:
    passed = _within(value, limit)
    return CheckResult(
        name=name,
        passed=passed,
        value=float(value) if np.isfinite(value) else float(limit) * 10,
        limit=float(limit),
        margin=margin,
        unit=unit,
        detail=detail,
    )


def bound_checks(gait: GaitFile, robot: RobotDescription) -> list[CheckResult]:
    b = envelope_bounds(gait, robot.control.command_rate_hz)
    lower, upper = robot.safe_position_limits()
    rates = robot.velocity_limits()
    accel = acceleration_limits(robot)
    s = robot.safety
    checks = []
    for j, joint in enumerate(robot.joints):
        low, high = b.lowest[j], b.highest[j]
        # How far past the envelope the reach goes on the worse side (≤ 0 when inside).
        excess = max(lower[j] - low, high - upper[j])
        twist = joint.kind == "twist"
        checks.append(
            _check(
                f"position:{joint.name}",
                excess,
                0.0,
                s.twist_margin if twist else s.position_margin,
                "rad",
                f"reach [{low:+.4f}, {high:+.4f}] rad within "
                f"[{lower[j]:+.4f}, {upper[j]:+.4f}]"
                + (" (twist: windup impossible)" if twist else ""),
            )
        )
        checks.append(
            _check(
                f"velocity:{joint.name}",
                b.max_abs_velocity[j],
                rates[j],
                0.0,
                "rad/s",
                f"max |dφ/dt| ≤ {b.max_abs_velocity[j]:.4f} rad/s, limit {rates[j]:.4f}",
            )
        )
        checks.append(
            _check(
                f"acceleration:{joint.name}",
                b.max_abs_acceleration[j],
                accel[j],
                0.0,
                "rad/s^2",
                f"max |d²φ/dt²| ≤ {b.max_abs_acceleration[j]:.3f} rad/s², PD criterion "
                f"{accel[j]:.1f}",
            )
        )
    return checks


def sampled_check(gait: GaitFile) -> CheckResult:
    """Dense samples against the proved bounds; value is the worst sampled/bound ratio."""
    c = coefficients(gait)
    b = gait_bounds(c)
    span = gait.duration if isinstance(gait.duration, float) else PERIODIC_SAMPLE_SPAN
    t = np.arange(0.0, span + 1e-12, 1.0 / SAMPLE_RATE_HZ)
    worst = 0.0
    for start in range(0, t.size, 20_000):  # bounded memory for long gaits
        chunk = t[start : start + 20_000]
        p, v = evaluate(c, chunk)
        a = accelerations(c, chunk)
        outside = np.maximum(b.lowest - p.min(axis=0), p.max(axis=0) - b.highest)
        worst = max(worst, 2.0 if np.any(outside > 1e-9) else 0.0)
        for sampled, bound in (
            (p, b.max_abs_position),
            (v, b.max_abs_velocity),
            (a, b.max_abs_acceleration),
        ):
            peak = np.abs(sampled).max(axis=0)
            ratio = np.where(bound > 0, peak / np.maximum(bound, 1e-300), 0.0)
            over = peak > bound + 1e-9
            worst = max(worst, float(ratio.max()), 2.0 if over.any() else 0.0)
            if not np.all(np.isfinite(sampled)):
                worst = math.inf
    return _check(
        "sampled",
        worst,
        1.0,
        0.0,
        "ratio",
        f"{t.size} samples at {SAMPLE_RATE_HZ:.0f} Hz over {span:.1f} s; largest sample / bound "
        f"{worst:.4f}",
    )


def sustained_tracking_error(error: np.ndarray, cycles: int) -> float:
    """The largest error held for ``cycles`` cycles in a row by any joint: the smallest value
    of each window of ``cycles`` samples, maximised — what the executor's tracking guard
    (``onboard.guards.tracking_error``) compares with its limit."""
    if error.shape[0] < cycles:
        return 0.0
    windows = np.lib.stride_tricks.sliding_window_view(error, cycles, axis=0)
    return float(windows.min(axis=-1).max())


def _sustained_tracking(error: np.ndarray, robot: RobotDescription) -> tuple[float, float, int]:
    """(sustained |set-point − measured|, the limit certification allows it, the guard's
    cycles) of ``error`` rows (time, joint) on ``robot``."""
    cycles = robot.safety.tracking_error_cycles
    limit = TRACKING_SHARE * robot.safety.tracking_error_limit
    return sustained_tracking_error(error, cycles), limit, cycles


def _largest_twist(position: np.ndarray, robot: RobotDescription) -> float:
    twist = robot.twist_mask()
    return float(np.abs(position[:, twist]).max()) if twist.any() else 0.0


def replay_prefix_failure(
    robot: RobotDescription, error: np.ndarray, position: np.ndarray
) -> str | None:
    """Why a replay whose rows so far are ``error`` (|set-point − measured|) and ``position``
    (measured), rad, (time, joint), already fails :func:`replay_checks`' tracking or twist
    check, or None.  Both values are maxima over the rows, so a replay that fails them here
    fails them in full: a search can stop such a candidate's replay early
    (``studio.sim.planned.GiveUp``, with ``robot`` bound) and score it the same."""
    sustained, limit, _ = _sustained_tracking(error, robot)
    if not _within(sustained, limit):
        return f"sustained tracking error {sustained:.4f} rad past {limit:.4f}"
    twist, bound = _largest_twist(position, robot), robot.twist_bound()
    if not _within(twist, bound):
        return f"|twist| {twist:.4f} rad past ±{bound:.4f}"
    return None


def replay_checks(replay: Replay, robot: RobotDescription) -> list[CheckResult]:
    bound = robot.twist_bound()
    measured_twist = _largest_twist(replay.position, robot)
    error = np.abs(replay.setpoint - replay.position)
    tracking = float(error.max()) if error.size else 0.0
    sustained, limit, cycles = _sustained_tracking(error, robot)
    return [
        _check(
            "replay:diverged",
            1.0 if replay.diverged else 0.0,
            0.0,
            0.0,
            "",
            replay.diverged or "the physics stayed finite",
        ),
        _check(
            "replay:guard_clamps",
            float(replay.guard_clamps),
            0.0,
            0.0,
            "count",
            f"{replay.guard_clamps} set-points clamped by the onboard guards (must be 0)",
        ),
        _check(
            "replay:tracking_error",
            sustained,
            limit,
            0.0,
            "rad",
            f"sustained |set-point − measured| {sustained:.4f} rad (the executor's tracking guard: "
            f"{cycles} cycles in a row) within {limit:.4f} = {TRACKING_SHARE:.0%} of its fault "
            f"limit; largest single sample {tracking:.4f} rad",
        ),
        _check(
            "replay:twist",
            measured_twist,
            bound,
            robot.safety.twist_margin,
            "rad",
            f"max measured |twist| {measured_twist:.4f} rad within ±{bound:.4f}",
        ),
    ]


def worst_patterns(steering: Steering, span: float) -> dict[str, Callable[[float], float]]:
    """The steering requests certification replays besides the closed loop: full authority
    either way, and full authority reversed as fast as the input's limits allow (a square wave
    whose half period is the time to sweep from −u_max to +u_max at the rate limit)."""
    u_max = steering.u_max
    sweep = 2.0 * u_max / steering.u_rate_max + steering.u_rate_max / steering.u_accel_max
    return {
        "u=+max": lambda t: u_max,
        "u=-max": lambda t: -u_max,
        "reversing": lambda t: u_max if math.floor(t / sweep) % 2 == 0 else -u_max,
    }


def steering_checks(gait: GaitFile, robot: RobotDescription, span: float) -> list[CheckResult]:
    """The replay checks (clamps, tracking, twist, divergence) under each worst pattern."""
    if gait.steering is None:
        return []
    checks: list[CheckResult] = []
    for name, request in worst_patterns(gait.steering, span).items():
        replay = replay_gait(gait, robot, duration=span, steering=SteeringRun(request=request))
        for check in replay_checks(replay, robot):
            checks.append(check.model_copy(update={"name": f"steering {name}:{check.name}"}))
    return checks


def stop_instants(span: float, command_dt: float) -> list[float]:
    """s of gait after which certification stops a run (:func:`stop_checks`): the first cycle
    of RUNNING, then the middles of :data:`STOPS` equal parts of the span."""
    return [command_dt, *(span * (k + 0.5) / STOPS for k in range(STOPS))]


def stop_checks(gait: GaitFile, robot: RobotDescription, span: float) -> list[CheckResult]:
    """The replay checks (clamps, tracking, twist, divergence) of runs stopped at each of
    :func:`stop_instants`: a replay of that much gait ramps out where a stop would, from the
    same state (steered closed-loop when the gait steers, as the certificate's replay)."""
    checks: list[CheckResult] = []
    for stop in stop_instants(span, 1.0 / robot.control.command_rate_hz):
        steering = SteeringRun() if gait.steering is not None else None
        replay = replay_gait(gait, robot, duration=stop, steering=steering)
        for check in replay_checks(replay, robot):
            name = f"{STOP_PREFIX}{stop:.2f} s:{check.name}"
            checks.append(check.model_copy(update={"name": name}))
    return checks


def retarget(gait: GaitFile, robot: RobotDescription) -> GaitFile:
    """``gait`` re-addressed to ``robot``'s current description (its hash), uncertified: for a
    gait made for an earlier revision of the same robot (same name, same joints in the same
    order), to be certified afresh against the description as it is now — the old certificate
    proved nothing about the new limits, so it is dropped, and so is any signature's meaning.
    Raises GaitFileError for another robot or other joints."""
    if gait.robot.name != robot.name or gait.joint_names != robot.joint_names:
        check_gait_for_robot(gait, robot)  # raises, naming the mismatch
    reference = gait.robot.model_copy(update={"description_hash": description_hash(robot)})
    return parse_gait(dump_gait(gait.model_copy(update={"robot": reference, "certificate": None})))


def certified_span(gait: GaitFile, replay_duration: float | None = None) -> float:
    """s of gait the certificate's replay covers: a gait with a duration, the whole of it (the
    executor runs all of it, and the certificate must speak for every second); a periodic one,
    ``replay_duration`` (default ``DEFAULT_DURATION``), which is then as long as the executor
    runs it.  Raises CertificationError for a ``replay_duration`` that is not a gait's own."""
    if isinstance(gait.duration, float):
        if replay_duration is not None and abs(replay_duration - gait.duration) > 1e-9:
            raise CertificationError(
                f"{gait.gait_id} runs {gait.duration:g} s: it is certified over all of them, "
                f"not {replay_duration:g} s (a replay span is for periodic gaits; to certify a "
                "shorter run, give the gait that duration)"
            )
        return gait.duration
    span = DEFAULT_DURATION if replay_duration is None else replay_duration
    if not (math.isfinite(span) and span > 0):
        raise CertificationError(f"replay span must be a positive number of s, got {span}")
    return span


def periodic_span(gait: GaitFile, seconds: float) -> float | None:
    """The ``replay_duration`` to give :func:`certify` for "``seconds`` s of gait if it is
    periodic": None for a gait with a duration of its own (certified over all of it)."""
    return None if isinstance(gait.duration, float) else seconds


def certify(
    gait: GaitFile, robot: RobotDescription, replay_duration: float | None = None
) -> Certification:
    """Run every check; a certified copy of ``gait`` when all pass (the replay only runs when the
    bounds pass: a gait outside the limits is refused before it moves a simulated joint).  The
    replay covers :func:`certified_span` s of gait between the ramps."""
    check_gait_for_robot(gait, robot)
    span = certified_span(gait, replay_duration)
    checks = bound_checks(gait, robot)
    checks.append(sampled_check(gait))
    if not all(c.passed for c in checks):
        return Certification(gait, tuple(checks), None, None)
    steering = SteeringRun() if gait.steering is not None else None
    replay = replay_gait(gait, robot, duration=span, steering=steering)
    checks.extend(replay_checks(replay, robot))
    if gait.steering is not None:
        checks.extend(steering_checks(gait, robot, span))
    checks.extend(stop_checks(gait, robot, span))
    metrics = replay.metrics() if replay.time.size > 1 else None
    if metrics is None or not all(c.passed for c in checks):
        return Certification(gait, tuple(checks), replay, metrics)
    b = envelope_bounds(gait, robot.control.command_rate_hz)
    certificate = Certificate(
        certified_at=now_utc(),
        code_version=__version__,
        bounds=tuple(
            JointBounds(
                joint=name,
                max_abs_position=float(b.max_abs_position[j]),
                max_abs_velocity=float(b.max_abs_velocity[j]),
                max_abs_acceleration=float(b.max_abs_acceleration[j]),
            )
            for j, name in enumerate(robot.joint_names)
        ),
        checks=tuple(checks),
        replay=metrics,
    )
    certified = parse_gait(dump_gait(gait.model_copy(update={"certificate": certificate})))
    return Certification(certified, tuple(checks), replay, metrics)
