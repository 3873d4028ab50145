"""Guards: pure functions between a desired set-point and the one that is sent.

Each guard takes the state it needs, the desired set-points of every joint (``(joint,)`` arrays,
robot order) and returns a :class:`GuardResult`: the command it lets through and a mask of the
joints it clamped, so the caller can log each clamp as an event (clamps are events, not faults).
The robot's executor and the studio's simulator call the same functions, so the simulator clamps
exactly as the robot does.  Units: rad, rad/s, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.robot import RobotDescription

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class GuardResult:
    """What a guard let through, and which joints it had to clamp."""

    guard: str
    command: FloatArray
    clamped: BoolArray

    @property
    def any_clamped(self) -> bool:
        return bool(self.clamped.any())

    def events(self, joint_names: tuple[str, ...], desired: FloatArray) -> list[str]:
        """One line per clamped joint: guard, joint, requested and applied value."""
        return [
            f"{self.guard}: {joint_names[i]} {desired[i]:+.4f} -> {self.command[i]:+.4f}"
            for i in np.flatnonzero(self.clamped)
        ]


@dataclass(frozen=True)
class Envelope:
    """The position envelope: the robot's hard stops less its safety margins, rad, (joint,)."""

    lower: FloatArray
    upper: FloatArray

    def __post_init__(self) -> None:
        if self.lower.shape != self.upper.shape or self.lower.ndim != 1:
            raise ValueError("envelope lower and upper must be (joint,) arrays of one shape")
        if not np.all(self.lower < self.upper):
            raise ValueError("envelope lower must be below upper for every joint")

    @classmethod
    def for_robot(cls, robot: RobotDescription) -> Envelope:
        lower, upper = robot.safe_position_limits()
        return cls(lower=lower, upper=upper)


def _check_finite(name: str, values: FloatArray) -> None:
    if not np.isfinite(values).all():
        raise ValueError(
            f"{name} holds NaN or inf at joints {np.flatnonzero(~np.isfinite(values))}"
        )


def envelope_guard(desired: FloatArray, envelope: Envelope) -> GuardResult:
    """Clamp set-points into the envelope; never lets a position outside it through.

    Raises ValueError on NaN/inf set-points (a fault, not something to clamp).
    """
    _check_finite("desired", desired)
    command = np.minimum(np.maximum(desired, envelope.lower), envelope.upper)
    return GuardResult("envelope", command, command != desired)


def rate_limit_guard(
    previous: FloatArray, desired: FloatArray, max_rate: FloatArray, dt: float
) -> GuardResult:
    """Limit the change from the previous set-point to ``max_rate · dt`` per joint.

    ``max_rate`` in rad/s (the description's velocity limits), ``dt`` in s (> 0).  Raises
    ValueError on NaN/inf or a non-positive ``dt``.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    _check_finite("desired", desired)
    _check_finite("previous", previous)
    step = max_rate * dt
    command = np.minimum(np.maximum(desired, previous - step), previous + step)
    return GuardResult("rate_limit", command, command != desired)


def rate_limit_ramp(
    previous: FloatArray, desired: FloatArray, max_rate: FloatArray, dt: float, cycles: int
) -> tuple[FloatArray, int]:
    """:func:`rate_limit_guard` applied ``cycles`` times towards a target held constant.

    Returns the set-point of every cycle, ``(cycles, joint)``, and the number of joint-cycles
    clamped.  Moving towards a fixed target at the rate limit has a closed form, so this equals
    the iterated guard (to rounding) in one vectorised call: the simulator's hot path.
    """
    if cycles < 1:
        raise ValueError(f"cycles must be at least 1, got {cycles}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    _check_finite("desired", desired)
    _check_finite("previous", previous)
    reach = np.arange(1, cycles + 1)[:, None] * (max_rate * dt)
    gap = desired - previous
    moved = np.minimum(np.maximum(gap, -reach), reach)
    return previous + moved, int(np.count_nonzero(moved != gap))


def setpoint_guards_track(
    previous: FloatArray,
    targets: FloatArray,
    envelope: Envelope,
    max_rate: FloatArray,
    dt: float,
) -> tuple[FloatArray, int, int]:
    """:func:`setpoint_guards` run over successive cycles' targets ``(cycle, joint)``, each
    cycle starting from the last one's command.

    Returns the commands ``(cycle, joint)`` and the joint-cycles each guard clamped (envelope,
    rate limit): the same floats and counts as calling :func:`setpoint_guards` cycle by cycle,
    with the finiteness checks and the envelope done once for all cycles (the simulator's hot
    path).  Raises ValueError as the per-cycle guards do.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    inside = envelope_guard(targets, envelope)
    _check_finite("previous", previous)
    step = max_rate * dt
    commands = np.empty_like(inside.command)
    command = previous
    for k, target in enumerate(inside.command):
        command = np.minimum(np.maximum(target, command - step), command + step)
        commands[k] = command
    limited = int(np.count_nonzero(commands != inside.command))
    return commands, int(np.count_nonzero(inside.clamped)), limited


def setpoint_guards(
    previous: FloatArray,
    desired: FloatArray,
    envelope: Envelope,
    max_rate: FloatArray,
    dt: float,
) -> tuple[FloatArray, GuardResult, GuardResult]:
    """Envelope, then rate limit: the set-point chain every command cycle runs, on the robot
    and in the studio's simulator alike.

    Returns the command and what each guard did (for clamp counts and events).  The result is
    inside the envelope whenever ``previous`` was (a clip of an in-envelope value towards an
    in-envelope target stays inside).
    """
    inside = envelope_guard(desired, envelope)
    limited = rate_limit_guard(previous, inside.command, max_rate, dt)
    return limited.command, inside, limited


# --- fault guards: what cannot be clamped away ------------------------------------------------

IntArray = npt.NDArray[np.int64]


def feedback_freshness(
    silent_cycles: IntArray, heard: BoolArray, limit: int, owed: bool = True
) -> tuple[IntArray, BoolArray]:
    """Cycles each node has been silent (0 when heard this cycle), and which reached ``limit``.

    ``owed``: whether the nodes have had time to answer the last commands sent.  A cycle in
    which they had not (the loop ran late and drained right after sending) is not counted as
    silence: a node is stale for missing replies it owed, not for a loop that did not wait.
    """
    silent = np.where(heard, 0, silent_cycles + (1 if owed else 0))
    return silent, silent >= limit


def tracking_error(
    measured: FloatArray, commanded: FloatArray, limit: float, streak: IntArray, cycles: int
) -> tuple[IntArray, BoolArray]:
    """Consecutive cycles each joint has been more than ``limit`` rad from its command, and
    which have been so for ``cycles`` (≥ 1) cycles (a transient is not a fault)."""
    if cycles < 1:
        raise ValueError(f"cycles must be at least 1, got {cycles}")
    over = np.abs(measured - commanded) > limit
    streak = np.where(over, streak + 1, 0)
    return streak, streak >= cycles


def tracking_error_run(
    measured: FloatArray, commanded: FloatArray, limit: float, streak: IntArray, cycles: int
) -> tuple[IntArray, BoolArray, float]:
    """:func:`tracking_error` over successive cycles ``(cycle, joint)``: the streak after the
    last cycle, which joints reached ``cycles`` at any cycle, and the largest |error| (rad).

    Equal to calling :func:`tracking_error` cycle by cycle, in a few vectorised operations.
    """
    if cycles < 1:
        raise ValueError(f"cycles must be at least 1, got {cycles}")
    error = np.abs(measured - commanded)
    over = error > limit
    worst = float(error.max())
    if not worst > limit:  # the usual case: every joint within the limit every cycle
        return np.zeros_like(streak), np.zeros(streak.shape, dtype=bool), worst
    n = over.shape[0]
    index = np.arange(n)[:, None]
    # Streak at cycle k: cycles since the last one within the limit, or the carried streak
    # plus k + 1 when every cycle so far was over it.
    last_within = np.maximum.accumulate(np.where(over, -1, index), axis=0)
    streaks: IntArray = np.where(last_within < 0, streak + index + 1, index - last_within)
    lost: BoolArray = np.any(streaks >= cycles, axis=0)
    return streaks[-1], lost, worst


def twist_windup(measured: FloatArray, twist_limit: FloatArray) -> BoolArray:
    """Joints whose measured angle is beyond ``twist_limit`` (rad; inf for non-twist joints)."""
    result: BoolArray = np.abs(measured) > twist_limit
    return result


def reply_plausible(position: FloatArray, lower: FloatArray, upper: FloatArray) -> BoolArray:
    """Reported angles inside the hard stops widened by a tolerance: anything else is a sensor
    or bus fault, not a state to act on."""
    result: BoolArray = (position >= lower) & (position <= upper)
    return result
