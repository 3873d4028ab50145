"""The set-point schedule of a run: gait time, ramp-in from the measured pose, ramp-out to zero.

Pure functions, shared by the executor and the studio's closed-loop replay, so that certification
replays exactly the set-points the robot will command.  Each joint blends with a smoothstep
``s(u) = 3u² − 2u³``, C¹ at both ends, over its own window of the ramp (:class:`RampWindows`):

* a chain without twist joints blends every joint over the whole ramp;
* a bend-twist chain turns its **twists first** (first half of the ramp-in), while the bends hold
  the measured, nearly straight pose — twisting a straight chain moves nothing but the links
  about their own axes — and then blends its bends in (second half).  Every intermediate pose is
  then the gait's own wave with smaller bends.  Blending both at once passes through poses that
  lift the chain: the EELS sidewinder's sustained tracking error on the ramp-in fell from 0.47
  to 0.23 rad in the MuJoCo replay.  The ramp-out runs the other way (bends first).

:func:`ramp_duration` gives the shortest ramp that keeps the blend under the set-point rate limit.
Units: rad, rad/s, s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RampWindows:
    """Per joint, the fractions ``[begin, end]`` of a ramp during which it blends, (joint,)."""

    in_begin: FloatArray
    in_end: FloatArray
    out_begin: FloatArray
    out_end: FloatArray

    @classmethod
    def for_kinds(cls, kinds: Sequence[str]) -> RampWindows:
        """Twists first on the way in and last on the way out, when the chain has both kinds."""
        twist = np.array([kind == "twist" for kind in kinds])
        if twist.all() or not twist.any():
            zeros, ones = np.zeros(twist.size), np.ones(twist.size)
            return cls(zeros, ones, zeros, ones)
        first, second = np.where(twist, 0.0, 0.5), np.where(twist, 0.5, 1.0)
        return cls(first, second, 1.0 - second, 1.0 - first)

    @property
    def in_width(self) -> FloatArray:
        return self.in_end - self.in_begin

    @property
    def out_width(self) -> FloatArray:
        return self.out_end - self.out_begin


def smoothstep(
    t_ramp: float, duration: float, begin: FloatArray | float = 0.0, end: FloatArray | float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """(s, ds/dt) at ``t_ramp`` s into a ramp of ``duration`` s, for a blend over the fractions
    ``[begin, end]`` of it (1, 0 for a zero-length ramp)."""
    begin, end = np.asarray(begin, dtype=np.float64), np.asarray(end, dtype=np.float64)
    if duration <= 0:
        return np.ones_like(begin), np.zeros_like(begin)
    span = (end - begin) * duration
    u = np.clip((t_ramp - begin * duration) / span, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / span


def ramp_in_target(
    phi: FloatArray,
    phi_dot: FloatArray,
    start: FloatArray,
    t_ramp: float,
    duration: float,
    windows: RampWindows,
) -> tuple[FloatArray, FloatArray]:
    """From the pose ``start`` onto the gait φ(t): (set-point, its rate)."""
    s, s_dot = smoothstep(t_ramp, duration, windows.in_begin, windows.in_end)
    return (1 - s) * start + s * phi, s * phi_dot + s_dot * (phi - start)


def ramp_out_target(
    phi: FloatArray, phi_dot: FloatArray, t_ramp: float, duration: float, windows: RampWindows
) -> tuple[FloatArray, FloatArray]:
    """From the gait φ(t) to the zero pose: (set-point, its rate)."""
    s, s_dot = smoothstep(t_ramp, duration, windows.out_begin, windows.out_end)
    return (1 - s) * phi, (1 - s) * phi_dot - s_dot * phi


def ramp_duration(
    distance: FloatArray,
    gait_rate: FloatArray,
    rate_limit: FloatArray,
    width: FloatArray | float = 1.0,
) -> float:
    """Shortest ramp (s) whose set-points stay under ``rate_limit`` (per joint, rad/s) while
    covering ``distance`` (rad) on top of a gait moving at up to ``gait_rate`` (rad/s), each joint
    blending over the fraction ``width`` of the ramp (:class:`RampWindows`).

    The blended rate is at most ``s(u)·gait_rate + ṡ(u)·distance`` with ṡ = 6u(1 − u)/T, so T
    must reach ``6u(1 − u)·distance / (rate_limit − s(u)·gait_rate)`` at every u (taken on a
    fine grid of u, rounded up by 1 %).  Raises ValueError when the gait alone reaches the rate
    limit of a joint.
    """
    distance, gait_rate, rate_limit = (
        np.asarray(a, dtype=np.float64) for a in (distance, gait_rate, rate_limit)
    )
    distance = distance / np.asarray(width, dtype=np.float64)  # a shorter window blends faster
    if np.any(gait_rate >= rate_limit):
        raise ValueError("the gait's own rate reaches the set-point rate limit")
    u = np.linspace(0.0, 1.0, 1001)[:, None]
    s = u * u * (3.0 - 2.0 * u)
    needed = 6.0 * u * (1.0 - u) * distance / (rate_limit - s * gait_rate)
    return 1.01 * float(needed.max())


RAMP_IN, RUNNING, RAMP_OUT, DONE = "RAMP_IN", "RUNNING", "RAMP_OUT", "DONE"
# s: a phase's end that falls on a cycle's instant ends it there, whatever the rounding of k·dt
# (0.15 − 0.05 is 0.09999999999999999 in floats).
BOUNDARY_TOLERANCE = 1e-9


@dataclass
class PhaseStepper:
    """The run's phases, cycle by cycle — the one sequencing the executor and the replay share.

    At each cycle's instant ``elapsed`` (s since the ramp-in began) :meth:`step` moves
    RAMP_IN → RUNNING once ``ramp_in`` s have passed, RUNNING → RAMP_OUT once ``run_for`` s of
    gait have passed (or ``stop``), and RAMP_OUT → DONE once ``ramp_out`` s have passed; each
    phase starts at the first cycle past the previous one's end.  ``t_ramp`` is the time into the
    current phase.  A DONE cycle commands nothing.
    """

    ramp_in: float
    run_for: float
    ramp_out: float
    phase: str = RAMP_IN
    start: float = 0.0  # s: the instant the current phase began

    def step(self, elapsed: float, stop: bool = False) -> bool:
        """Advance to the phase of instant ``elapsed``; True when the phase changed."""
        t = elapsed - self.start + BOUNDARY_TOLERANCE
        if self.phase == RAMP_IN and t >= self.ramp_in:
            self.phase, self.start = RUNNING, elapsed
        elif self.phase == RUNNING and (stop or t >= self.run_for):
            self.phase, self.start = RAMP_OUT, elapsed
        elif self.phase == RAMP_OUT and t >= self.ramp_out:
            self.phase = DONE
        else:
            return False
        return True

    def t_ramp(self, elapsed: float) -> float:
        return elapsed - self.start


def schedule_target(
    phase: str,
    phi: FloatArray,
    phi_dot: FloatArray,
    start: FloatArray,
    t_ramp: float,
    ramp_in: float,
    ramp_out: float,
    windows: RampWindows,
) -> tuple[FloatArray, FloatArray]:
    """The command law's (set-point, rate) before the guards, in ``phase`` with the gait at
    (φ, φ̇) and ``t_ramp`` s into the phase: the gait while RUNNING, blended in from the pose
    ``start`` during RAMP_IN, out to zero during RAMP_OUT.  Raises ValueError for another
    phase."""
    if phase == RUNNING:
        return phi, phi_dot
    if phase == RAMP_IN:
        return ramp_in_target(phi, phi_dot, start, t_ramp, ramp_in, windows)
    if phase == RAMP_OUT:
        return ramp_out_target(phi, phi_dot, t_ramp, ramp_out, windows)
    raise ValueError(f"no set-points in phase {phase!r}")
