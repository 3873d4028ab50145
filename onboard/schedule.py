"""The set-point schedule of a run: gait time, ramp-in from the measured pose, ramp-out to zero.

Pure functions, shared by the executor and the studio's closed-loop replay, so that certification
replays exactly the set-points the robot will command.  Both ramps blend with a smoothstep
``s(u) = 3u² − 2u³`` (u = t_ramp / duration), C¹ at both ends; :func:`ramp_duration` gives the
shortest ramp that keeps the blend under the set-point rate limit.  Units: rad, rad/s, s.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def smoothstep(t_ramp: float, duration: float) -> tuple[float, float]:
    """(s, ds/dt) at ``t_ramp`` s into a ramp of ``duration`` s (1, 0 for a zero-length ramp)."""
    if duration <= 0:
        return 1.0, 0.0
    u = min(1.0, max(0.0, t_ramp / duration))
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / duration


def ramp_in_target(
    phi: FloatArray, phi_dot: FloatArray, start: FloatArray, t_ramp: float, duration: float
) -> tuple[FloatArray, FloatArray]:
    """From the pose ``start`` onto the gait φ(t): (set-point, its rate)."""
    s, s_dot = smoothstep(t_ramp, duration)
    return (1 - s) * start + s * phi, s * phi_dot + s_dot * (phi - start)


def ramp_out_target(
    phi: FloatArray, phi_dot: FloatArray, t_ramp: float, duration: float
) -> tuple[FloatArray, FloatArray]:
    """From the gait φ(t) to the zero pose: (set-point, its rate)."""
    s, s_dot = smoothstep(t_ramp, duration)
    return (1 - s) * phi, (1 - s) * phi_dot - s_dot * phi


def ramp_duration(distance: FloatArray, gait_rate: FloatArray, rate_limit: FloatArray) -> float:
    """Shortest ramp (s) whose set-points stay under ``rate_limit`` (per joint, rad/s) while
    covering ``distance`` (rad) on top of a gait moving at up to ``gait_rate`` (rad/s).

    The blended rate is at most ``s(u)·gait_rate + ṡ(u)·distance`` with ṡ = 6u(1 − u)/T, so T
    must reach ``6u(1 − u)·distance / (rate_limit − s(u)·gait_rate)`` at every u (taken on a
    fine grid of u, rounded up by 1 %).  Raises ValueError when the gait alone reaches the rate
    limit of a joint.
    """
    distance, gait_rate, rate_limit = (
        np.asarray(a, dtype=np.float64) for a in (distance, gait_rate, rate_limit)
    )
    if np.any(gait_rate >= rate_limit):
        raise ValueError("the gait's own rate reaches the set-point rate limit")
    u = np.linspace(0.0, 1.0, 1001)[:, None]
    s = u * u * (3.0 - 2.0 * u)
    needed = 6.0 * u * (1.0 - u) * distance / (rate_limit - s * gait_rate)
    return 1.01 * float(needed.max())
