"""All the actuator nodes of a robot on one python-can bus, moving a plant.

:class:`FirmwareSim` is the lock-step core: :meth:`FirmwareSim.advance` alternates draining the
bus (each frame to the node with its ID, each reply back on the bus to the host ID) and physics
steps, so a test in one process is deterministic.  Frames for IDs it does not own, extended or
remote frames are not its business and are only counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np
import numpy.typing as npt

from firmware_sim.node import ActuatorNode
from shared.robot import RobotDescription

FloatArray = npt.NDArray[np.float64]


class Plant(Protocol):
    position: FloatArray
    velocity: FloatArray

    def step(self, torque: FloatArray, dt: float) -> None: ...


@dataclass
class BusCounters:
    frames: int = 0
    not_for_us: int = 0
    replies_sent: int = 0


@dataclass
class FirmwareSim:
    robot: RobotDescription
    bus: can.BusABC
    plant: Plant
    physics_dt: float = 0.001  # s
    time: float = 0.0
    counters: BusCounters = field(default_factory=BusCounters)

    def __post_init__(self) -> None:
        if not self.physics_dt > 0:
            raise ValueError("physics_dt must be positive")
        self.nodes = [
            ActuatorNode(
                can_id=joint.can_id,
                model=self.robot.actuator_of(index),
                torque_limit=joint.torque_limit,
            )
            for index, joint in enumerate(self.robot.joints)
        ]
        self._by_id = {node.can_id: index for index, node in enumerate(self.nodes)}
        self.torque = np.zeros(self.robot.n_joints)

    def poll(self) -> int:
        """Handle every frame waiting on the bus now; returns how many were read."""
        read = 0
        while (message := self.bus.recv(timeout=0.0)) is not None:
            read += 1
            self.counters.frames += 1
            index = self._by_id.get(message.arbitration_id)
            if index is None or message.is_extended_id or message.is_remote_frame:
                self.counters.not_for_us += 1
                continue
            reply = self.nodes[index].handle(
                bytes(message.data),
                self.time,
                float(self.plant.position[index]),
                float(self.plant.velocity[index]),
            )
            if reply is not None:
                self.bus.send(
                    can.Message(
                        arbitration_id=self.robot.host_can_id, data=reply, is_extended_id=False
                    )
                )
                self.counters.replies_sent += 1
        return read

    def step(self) -> None:
        """One physics step: every node's torque law, then the plant."""
        position, velocity = self.plant.position, self.plant.velocity
        for index, node in enumerate(self.nodes):
            self.torque[index] = node.compute_torque(
                self.time, float(position[index]), float(velocity[index])
            )
        self.plant.step(self.torque, self.physics_dt)
        self.time += self.physics_dt

    def advance(self, duration: float) -> None:
        """Lock-step: poll the bus, then one physics step, for ``duration`` seconds."""
        for _ in range(max(1, round(duration / self.physics_dt))):
            self.poll()
            self.step()
