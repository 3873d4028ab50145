"""A scripted host drives the simulated actuators over a python-can ``virtual`` bus."""

from __future__ import annotations

import math
import uuid

import can
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants import IdealPlant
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
        plant.step(np.full(robot.n_joints, 150.0), 0.001)
    upper = robot.position_limits()[1]
    np.testing.assert_array_equal(plant.position, upper)
    assert plant.position[0] == pytest.approx(2 * math.pi)  # the twist stop
    np.testing.assert_array_equal(plant.velocity, 0.0)
    for _ in range(10):
        plant.step(np.full(robot.n_joints, -150.0), 0.001)
    assert np.all(plant.position < upper)  # and it can leave the stop again
