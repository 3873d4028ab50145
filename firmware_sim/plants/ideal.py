"""The ``ideal`` plant: every joint an independent inertia with viscous damping (numpy only).

Integrated with semi-implicit Euler at the caller's step (≥ 1 kHz by default).  The description's
hard stops stall a joint: it stops at the limit and loses the velocity that drove it there (the
EELS twist stops at ±2π behave so).  Units: rad, rad/s, N·m, kg·m², s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from firmware_sim.torque import TorqueLaw
from shared.robot import RobotDescription

FloatArray = npt.NDArray[np.float64]
DEFAULT_INERTIA = 0.5  # kg·m² per joint: reflected rotor plus the link it swings (modelled)


@dataclass
class IdealPlant:
    robot: RobotDescription
    inertia: FloatArray | None = None  # (joint,) kg·m²; default DEFAULT_INERTIA + armature
    damping: FloatArray | None = None  # (joint,) N·m·s/rad; default the description's
    position: FloatArray = field(init=False)
    velocity: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        n = self.robot.n_joints
        physics = self.robot.physics
        self._inertia = (
            np.full(n, DEFAULT_INERTIA + physics.joint_armature)
            if self.inertia is None
            else np.asarray(self.inertia, dtype=np.float64)
        )
        self._damping = (
            np.full(n, physics.joint_damping)
            if self.damping is None
            else np.asarray(self.damping, dtype=np.float64)
        )
        if self._inertia.shape != (n,) or np.any(self._inertia <= 0):
            raise ValueError(f"inertia must be {n} positive values (kg·m²)")
        self.lower, self.upper = self.robot.position_limits()
        self.position = np.zeros(n)
        self.velocity = np.zeros(n)
        self.time = 0.0

    def hold(self, joint: int, position: float) -> None:
        """Hold a joint still at ``position`` (a locked-joint fault)."""
        self.position[joint] = position
        self.velocity[joint] = 0.0

    def step(self, law: TorqueLaw, dt: float) -> None:
        """Advance by ``dt`` seconds under the nodes' ``law``, its torque taken at the step's
        start (explicit: this plant's step is the caller's, ≥ 1 kHz)."""
        torque = law.torque(self.position, self.velocity)
        acceleration = (torque - self._damping * self.velocity) / self._inertia
        self.velocity = self.velocity + acceleration * dt
        self.position = self.position + self.velocity * dt
        stalled = (self.position <= self.lower) | (self.position >= self.upper)
        if stalled.any():
            self.position = np.clip(self.position, self.lower, self.upper)
            self.velocity = np.where(stalled, 0.0, self.velocity)
        self.time += dt
