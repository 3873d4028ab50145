"""The torque every node commands over one physics step, as a law of its joint's state.

An MIT actuator's firmware runs ``τ = kp (p_des − p) + kd (v_des − v) + t_ff`` at tens of kHz,
far above the 2 ms physics step: over a step it is a continuous law of the joint's angle and
rate, not a torque held still.  :class:`TorqueLaw` carries it so: per joint (robot order),
``τ = clip(constant − stiffness·q − damping·q̇, ±limit)`` with q, q̇ the plant's own joint state.
A plant integrates it as it can: the MuJoCo plant hands it to MuJoCo as an affine actuator, so
the integrator (the description's ``implicitfast``) treats the damping implicitly, exactly as
it treats the studio's position servo, which runs the same law
(``shared.mjcf``); the ideal plant evaluates it at the start of each step.

Units: N·m, N·m/rad, N·m·s/rad, rad, rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TorqueLaw:
    """Per joint: ``τ = clip(constant − stiffness·q − damping·q̇, −limit, limit)``."""

    constant: FloatArray  # N·m
    stiffness: FloatArray  # N·m/rad
    damping: FloatArray  # N·m·s/rad
    limit: FloatArray  # N·m

    @classmethod
    def fixed(cls, torque: FloatArray, limit: float = np.inf) -> TorqueLaw:
        """A law that is one torque whatever the state (``torque`` (joint,), N·m)."""
        torque = np.asarray(torque, dtype=np.float64)
        zeros = np.zeros_like(torque)
        return cls(torque, zeros, zeros, np.full_like(torque, limit))

    def torque(self, position: FloatArray, velocity: FloatArray) -> FloatArray:
        """The law's torque at joint state (``position``, ``velocity``), saturated."""
        raw = self.constant - self.stiffness * position - self.damping * velocity
        return np.clip(raw, -self.limit, self.limit)
