"""The command law a gait declares: what every MIT command frame's velocity set-point is.

The actuators run ``τ = kp (p_des − q) + kd (v_des − q̇) + t_ff`` (``shared.mit``).  A gait file
names the v_des it is certified under (``GaitFile.command_law``), and the executor sends exactly
that, so the law the studio's replay certifies is the law the robot runs:

* ``"position"`` (the default, every version 1 file): v_des = 0, so the damping term brakes
  the motion, ``τ = kp (p − q) − kd q̇``;
* ``"rate_feedforward"``: v_des = the guarded set-point's own rate over the last command cycle,
  ``(p_k − p_{k−1}) / dt``, so the damping acts on the tracking error's rate instead,
  ``τ = kp (p − q) + kd (ṗ − q̇)``.  On the searched EELS formula it cuts the sustained tracking
  error from 0.34 to 0.22 rad over the same motion (``docs/results.md``).

The rate is the backward difference of what was sent, known on both sides to the bit: no
analytic derivative of the formula, the ramps, the steering or the guards is needed, and a
clamped set-point's rate is the rate the guards let through.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

CommandLaw = Literal["position", "rate_feedforward"]
COMMAND_LAWS: tuple[CommandLaw, ...] = ("position", "rate_feedforward")

FloatArray = npt.NDArray[np.float64]


def velocity_setpoints(
    law: CommandLaw, previous: npt.ArrayLike, setpoints: npt.ArrayLike, dt: float
) -> FloatArray:
    """v_des for each command cycle of ``setpoints`` (cycle, joint), rad/s, under ``law``;
    ``previous`` (joint,) is the set-point sent in the cycle before the first.  Raises
    ValueError for an unknown law or a non-positive ``dt``."""
    if law not in COMMAND_LAWS:
        raise ValueError(f"unknown command law {law!r}; one of {', '.join(COMMAND_LAWS)}")
    if not dt > 0:
        raise ValueError(f"the command period must be positive, got {dt}")
    p = np.asarray(setpoints, dtype=np.float64)
    if law == "position":
        return np.zeros_like(p)
    before = np.empty_like(p)
    before[0] = previous
    before[1:] = p[:-1]
    velocity: FloatArray = (p - before) / dt
    return velocity
