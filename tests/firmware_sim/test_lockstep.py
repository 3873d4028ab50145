"""A scripted host drives the simulated actuators over a python-can ``virtual`` bus."""

from __future__ import annotations

import math
import uuid

import can
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants import IdealPlant
from firmware_sim.torque import TorqueLaw
from shared.mit import ENTER_MOTOR_MODE, MitRanges, decode_replies, encode_commands
from shared.robot import load_robot


@pytest.fixture
def buses():  # type: ignore[no-untyped-def]
    channel = f"fwsim-{uuid.uuid4()}"
    host = can.Bus(interface="virtual", channel=channel)
    firmware = can.Bus(interface="virtual", channel=channel)
    yield host, firmware
    host.shutdown()
    firmware.shutdown()


def _replies(host: can.BusABC) -> list[can.Message]:
    out = []
    while (message := host.recv(timeout=0.0)) is not None:
        out.append(message)
    return out


def test_a_scripted_host_makes_every_joint_track_a_sine(buses) -> None:  # type: ignore[no-untyped-def]
    host, firmware = buses
    robot = load_robot("eels")
    sim = FirmwareSim(robot, firmware, IdealPlant(robot), physics_dt=0.001)
    ranges = MitRanges.for_robot(robot)
    ids = robot.can_ids()
    for can_id in ids:
        host.send(can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False))
    sim.advance(0.005)
    assert len(_replies(host)) == robot.n_joints
    amplitude, frequency = 0.5, 0.5  # rad, Hz: within the 5 rad/s set-point limit
    errors = []
    for cycle in range(300):  # 3 s at 100 Hz
        t = cycle * 0.01
        target = amplitude * np.sin(2 * math.pi * frequency * t + np.arange(robot.n_joints))
        rate = (
            amplitude
            * 2
            * math.pi
            * frequency
            * np.cos(2 * math.pi * frequency * t + np.arange(robot.n_joints))
        )
        frames = encode_commands(target, rate, robot.control.kp, robot.control.kd, 0.0, ranges)
        for can_id, frame in zip(ids, frames, strict=True):
            host.send(
                can.Message(arbitration_id=can_id, data=frame.tobytes(), is_extended_id=False)
            )
        sim.advance(0.01)
        replies = _replies(host)
        assert len(replies) == robot.n_joints
        decoded = decode_replies(np.array([list(m.data) for m in replies], dtype=np.uint8), ranges)
        assert sorted(decoded.actuator_id.tolist()) == list(ids)
        if t > 1.0:  # after the start-up transient
            errors.append(np.max(np.abs(sim.plant.position - target)))
    # The PD (kp 1000, kd 50) with the rate feed-forward on a 0.6 kg·m² joint tracks a 0.5 Hz,
    # 0.5 rad sine with 100 Hz set-points within 0.02 rad (measured 0.0074 rad).
    assert max(errors) < 0.02
    assert all(node.counters.watchdog_trips == 0 for node in sim.nodes)


def test_silence_trips_every_watchdog(buses) -> None:  # type: ignore[no-untyped-def]
    host, firmware = buses
    robot = load_robot("seels")
    sim = FirmwareSim(robot, firmware, IdealPlant(robot))
    for can_id in robot.can_ids():
        host.send(can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False))
    sim.advance(0.2)  # no commands after entering motor mode: 100 ms watchdog
    assert all(node.counters.watchdog_trips == 1 for node in sim.nodes)


def test_frames_for_others_are_ignored(buses) -> None:  # type: ignore[no-untyped-def]
    host, firmware = buses
    robot = load_robot("eels")
    sim = FirmwareSim(robot, firmware, IdealPlant(robot))
    host.send(can.Message(arbitration_id=0x55, data=ENTER_MOTOR_MODE, is_extended_id=False))
    host.send(can.Message(arbitration_id=1, data=ENTER_MOTOR_MODE, is_extended_id=True))
    sim.advance(0.002)
    assert sim.counters.not_for_us == 2
    assert _replies(host) == []


def test_hard_stops_stall_the_joint() -> None:
    robot = load_robot("eels")
    plant = IdealPlant(robot)
    for _ in range(5000):
        plant.step(TorqueLaw.fixed(np.full(robot.n_joints, 150.0)), 0.001)
    upper = robot.position_limits()[1]
    np.testing.assert_array_equal(plant.position, upper)
    assert plant.position[0] == pytest.approx(2 * math.pi)  # the twist stop
    np.testing.assert_array_equal(plant.velocity, 0.0)
    for _ in range(10):
        plant.step(TorqueLaw.fixed(np.full(robot.n_joints, -150.0)), 0.001)
    assert np.all(plant.position < upper)  # and it can leave the stop again


class _SlowPlant(IdealPlant):
    """An ideal plant that takes 3 ms of wall time per 1 ms physics step, so that the real-time
    loop is always catching up; at its ``send_at``-th step the host sends a command (a frame
    that arrives in the middle of a catch-up), and each step records how many replies the host
    has by then."""

    def __init__(self, robot, host: can.BusABC, send_at: int) -> None:  # type: ignore[no-untyped-def]
        super().__init__(robot)
        self.host, self.send_at, self.steps = host, send_at, 0
        self.replies_at_step: list[int] = []
        self.received: list[can.Message] = []

    def step(self, law: TorqueLaw, dt: float) -> None:
        import time  # noqa: PLC0415

        time.sleep(0.003)
        super().step(law, dt)
        self.steps += 1
        self.received += _replies(self.host)
        self.replies_at_step.append(len(self.received))
        if self.steps == self.send_at:
            self.host.send(
                can.Message(arbitration_id=1, data=ENTER_MOTOR_MODE, is_extended_id=False)
            )


def test_a_frame_arriving_during_a_catch_up_is_answered_within_one_physics_step(buses) -> None:  # type: ignore[no-untyped-def]
    import threading  # noqa: PLC0415

    host, firmware = buses
    robot = load_robot("eels")
    plant = _SlowPlant(robot, host, send_at=20)
    sim = FirmwareSim(robot, firmware, plant, physics_dt=0.001)
    stop = threading.Event()
    thread = threading.Thread(target=sim.run_realtime, args=(stop, lambda s: None))
    thread.start()
    try:
        deadline = 200
        while plant.steps < 40 and deadline:
            stop.wait(0.01)
            deadline -= 1
    finally:
        stop.set()
        thread.join(timeout=5)
    assert plant.steps >= 40
    assert sim.behind_s > 0.01  # it was catching up the whole time
    # Sent at the end of step 20; read by the loop before step 21; so the host holds the
    # reply by the end of step 21 (counted in steps, not in wall time: lock-step by design).
    assert plant.replies_at_step[19] == 0
    assert plant.replies_at_step[20] == 1, plant.replies_at_step[18:25]
