"""All the actuator nodes of a robot on one python-can bus, moving a plant.

:class:`FirmwareSim` alternates draining the bus (each frame to the node with its ID, each reply
back on the bus to the host ID) and physics steps.  :meth:`FirmwareSim.advance` does so in
lock-step (deterministic tests in one process); :meth:`FirmwareSim.run_realtime` paces the
physics to the wall clock and reports how far behind it ever fell.  Frames for IDs it does not
own, extended or remote frames are not its business and are only counted.  An optional
:class:`~firmware_sim.faults.FaultInjector` alters what the nodes say and do.
"""

from __future__ import annotations

import heapq
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import can
import numpy as np
import numpy.typing as npt

from firmware_sim.faults import FaultInjector
from firmware_sim.imu import ImuErrors, ImuSim
from firmware_sim.node import ActuatorNode
from firmware_sim.pose import PoseErrors, PoseSim
from firmware_sim.torque import TorqueLaw
from shared.robot import RobotDescription

FloatArray = npt.NDArray[np.float64]


class Plant(Protocol):
    """What the nodes move: joint state arrays in robot order, stepped under the nodes' torque
    laws (``firmware_sim.torque``)."""

    @property
    def position(self) -> FloatArray: ...

    @property
    def velocity(self) -> FloatArray: ...

    def step(self, law: TorqueLaw, dt: float) -> None: ...  # every node's law for dt s

    def hold(self, joint: int, position: float) -> None: ...


@runtime_checkable
class BodyPlant(Protocol):
    """A plant that knows where its links are, so an IMU can be fixed to one."""

    def link_attitude(self, link: int) -> FloatArray: ...  # (w, x, y, z) in the world

    def link_angular_velocity(self, link: int) -> FloatArray: ...  # rad/s, link axes

    def chassis_origin(self) -> FloatArray: ...  # m, the links' mean centre in the world


@dataclass
class BusCounters:
    frames: int = 0
    not_for_us: int = 0
    replies_sent: int = 0
    sensor_frames_sent: int = 0  # IMU and position-source frames
    lost_to_bus_off: int = 0
    send_errors: int = 0


@dataclass
class FirmwareSim:
    robot: RobotDescription
    bus: can.BusABC
    plant: Plant
    physics_dt: float = 0.001  # s
    faults: FaultInjector | None = None
    time: float = 0.0
    counters: BusCounters = field(default_factory=BusCounters)
    behind_s: float = 0.0  # real-time mode: the worst lag behind the wall clock, s
    # Listeners that see every frame read from the bus and every reply sent (a lossless tap:
    # a second socket can drop frames when its receive buffer overflows).
    taps: list[can.Listener] = field(default_factory=list)
    imu_errors: ImuErrors = field(default_factory=ImuErrors)
    # The position source (a localization system stand-in): None, the default, sends nothing.
    pose_errors: PoseErrors | None = None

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
        self._limits = np.array([joint.torque_limit for joint in self.robot.joints])
        # Frames held back (delayed replies, the IMU's latency): (due, seq, CAN ID, data).
        self._pending: list[tuple[float, int, int, bytes]] = []
        self._sequence = 0
        self._frozen: dict[int, float] = {}  # encoder faults: joint -> reported position
        self._locked: dict[int, float] = {}  # locked joints: joint -> held position
        # The IMU: on whenever the description names one and the plant has bodies.
        self.imu: ImuSim | None = None
        # The plant as one with bodies, or None: checked once (the protocol check is slow and
        # the sensors are sampled every physics step).
        self._body: BodyPlant | None = self.plant if isinstance(self.plant, BodyPlant) else None
        if self.robot.imu is not None and self._body is not None:
            self.imu = ImuSim(self.robot.imu, self.imu_errors, self.faults)
        self.pose: PoseSim | None = None
        if self.robot.pose is not None and self._body is not None and self.pose_errors is not None:
            self.pose = PoseSim(self.robot.pose, self.pose_errors, self.faults)

    # --- frames ------------------------------------------------------------------------------

    def _sensed(self, index: int) -> tuple[float, float]:
        if index in self._frozen:
            return self._frozen[index], 0.0
        return float(self.plant.position[index]), float(self.plant.velocity[index])

    def _send(self, data: bytes, arbitration_id: int | None = None) -> None:
        if self.faults is not None and self.faults.bus_off(self.time):
            self.counters.lost_to_bus_off += 1
            return
        message = can.Message(
            arbitration_id=self.robot.host_can_id if arbitration_id is None else arbitration_id,
            data=data,
            is_extended_id=False,
            timestamp=time.time(),
        )
        try:
            self.bus.send(message)
            if arbitration_id is None:
                self.counters.replies_sent += 1
            else:
                self.counters.sensor_frames_sent += 1
        except can.CanError:
            self.counters.send_errors += 1
            return
        for tap in self.taps:
            tap.on_message_received(message)

    def _flush_due(self) -> None:
        while self._pending and self._pending[0][0] <= self.time:
            _, _, can_id, data = heapq.heappop(self._pending)
            self._send(data, None if can_id < 0 else can_id)

    def poll(self) -> int:
        """Handle every frame waiting on the bus now; returns how many were read."""
        self._flush_due()
        read = 0
        while (message := self.bus.recv(timeout=0.0)) is not None:
            read += 1
            self.handle(message)
        return read

    def handle(self, message: can.Message) -> None:
        """One frame from the bus: to its node, and the node's reply (if any) back out."""
        self.counters.frames += 1
        for tap in self.taps:
            tap.on_message_received(message)
        if self.faults is not None and self.faults.bus_off(self.time):
            self.counters.lost_to_bus_off += 1
            return
        index = self._by_id.get(message.arbitration_id)
        if index is None or message.is_extended_id or message.is_remote_frame:
            self.counters.not_for_us += 1
            return
        node = self.nodes[index]
        if self.faults is not None and self.faults.dead(node.can_id, self.time):
            self.faults.counts["dead"] += 1
            return
        position, velocity = self._sensed(index)
        reply = node.handle(bytes(message.data), self.time, position, velocity)
        if reply is None:
            return
        delay = 0.0
        if self.faults is not None:
            altered = self.faults.reply(node.can_id, reply, self.time)
            if altered is None:
                return
            reply, delay = altered
        if delay > 0.0:
            self._sequence += 1
            heapq.heappush(self._pending, (self.time + delay, self._sequence, -1, reply))
        else:
            self._send(reply)

    # --- physics -----------------------------------------------------------------------------

    def _apply_stuck_faults(self) -> None:
        if self.faults is None:
            return
        for index, node in enumerate(self.nodes):
            mode = self.faults.stuck(node.can_id, self.time)
            if mode == "encoder" and index not in self._frozen:
                self._frozen[index] = float(self.plant.position[index])
            elif mode == "locked" and index not in self._locked:
                self._locked[index] = float(self.plant.position[index])

    def step(self) -> None:
        """One physics step: every node's torque law, then the plant under those laws.

        ``torque`` keeps what each node computes at the step's start (what its replies
        report); the plant integrates the laws themselves (``firmware_sim.torque``)."""
        self._apply_stuck_faults()
        n = len(self.nodes)
        constant, stiffness, damping = np.zeros(n), np.zeros(n), np.zeros(n)
        for index, node in enumerate(self.nodes):
            if self.faults is not None and self.faults.dead(node.can_id, self.time):
                self.torque[index] = 0.0  # a dead node drives nothing (its law stays 0)
                continue
            position, velocity = self._sensed(index)
            c, k, d = node.law(self.time, position, velocity)
            self.torque[index] = node.torque
            if index in self._frozen:  # a frozen encoder: the law of a constant reading
                c, k, d = c - k * position - d * velocity, 0.0, 0.0
            constant[index], stiffness[index], damping[index] = c, k, d
        self.plant.step(TorqueLaw(constant, stiffness, damping, self._limits), self.physics_dt)
        for index, held in self._locked.items():
            self.plant.hold(index, held)
        self.time += self.physics_dt
        self._sample_sensors()

    def _sample_sensors(self) -> None:
        imu, pose, plant, now = self.imu, self.pose, self._body, self.time + 1e-12
        imu_due = imu is not None and now >= imu.next_due
        pose_due = pose is not None and now >= pose.next_due
        if plant is None or not (imu_due or pose_due):
            return
        frames: list[tuple[float, int, bytes]] = []
        if imu is not None and imu_due and self.robot.imu is not None:
            link = self.robot.imu.link
            frames += imu.sample(
                self.time, plant.link_attitude(link), plant.link_angular_velocity(link)
            )
        if pose is not None and pose_due:
            frames += pose.sample(self.time, plant.chassis_origin())
        for due, can_id, data in frames:
            self._sequence += 1
            heapq.heappush(self._pending, (due, self._sequence, can_id, data))
        self._flush_due()

    def advance(self, duration: float) -> None:
        """Lock-step: poll the bus, then one physics step, for ``duration`` seconds."""
        for _ in range(max(1, round(duration / self.physics_dt))):
            self.poll()
            self.step()

    def advance_to(self, until: float) -> None:
        """Lock-step until simulated time reaches ``until`` (s)."""
        while self.time < until - 1e-12:
            self.poll()
            self.step()
        self.poll()

    def run_realtime(self, stop: threading.Event, on_step: object = None) -> None:
        """Keep simulated time on the wall clock until ``stop`` is set.

        Between physics steps it waits *in* the bus receive, so a frame is handled as soon as
        it arrives (reply latency ≈ the bus's, not a physics step) and the clock is read once
        per wake-up.  When it falls behind it runs the missed steps back to back, up to
        :data:`MAX_CATCH_UP` steps, and handles the frames that have arrived between every two
        of them, so a reply never waits more than one physics step behind its command; beyond
        that it records the lag in ``behind_s`` and resets the schedule rather than racing.
        """
        origin = time.monotonic() - self.time
        while not stop.is_set():
            now = time.monotonic()
            due = now - origin
            steps = 0
            while self.time + self.physics_dt <= due + 1e-12:
                if steps == MAX_CATCH_UP:
                    self.behind_s = max(self.behind_s, due - self.time)
                    origin = now - self.time
                    break
                if steps:
                    self.poll()  # frames that came in during the previous step
                else:
                    self._flush_due()
                self.step()
                steps += 1
                if callable(on_step):
                    on_step(self)
            if steps > 1:
                self.behind_s = max(self.behind_s, (steps - 1) * self.physics_dt)
            wait = origin + self.time + self.physics_dt - now
            message = self.bus.recv(timeout=max(0.0, min(wait, 0.05)))
            if message is not None:
                self.handle(message)
                while (message := self.bus.recv(timeout=0.0)) is not None:
                    self.handle(message)


MAX_CATCH_UP = 200  # physics steps run back to back before the schedule is reset
