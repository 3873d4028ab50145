from __future__ import annotations

import time

import can
import pytest

from firmware_sim.monitor import BusMonitor
from shared.mit import ENTER_MOTOR_MODE, MitRanges, encode_commands, encode_replies
from shared.robot import load_robot

ROBOT = load_robot("eels")
RANGES = MitRanges.from_model(ROBOT.actuator_of(0))


def message(can_id: int, data: bytes, t: float = 0.0) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, timestamp=t)


def test_decodes_and_classifies_every_frame() -> None:
    monitor = BusMonitor(ROBOT)
    monitor.on_message_received(message(2, ENTER_MOTOR_MODE))
    monitor.on_message_received(
        message(2, encode_commands(0.5, 1.0, 1000, 50, 2.0, RANGES)[0].tobytes())
    )
    monitor.on_message_received(message(0, encode_replies(2, 0.49, 0.9, 1.0, RANGES)[0].tobytes()))
    monitor.on_message_received(message(2, b"\x01\x02"))
    monitor.on_message_received(message(0x321, b"\x00"))
    kinds = [r.kind for r in monitor.records]
    assert kinds == ["enter", "command", "reply", "malformed", "other"]
    command = monitor.records[1]
    assert command.joint == "bend_00"
    assert command.fields["p"] == pytest.approx(0.5, abs=float(RANGES.lsb("p")))
    reply = monitor.records[2]
    assert reply.joint == "bend_00"
    assert reply.fields["v"] == pytest.approx(0.9, abs=float(RANGES.lsb("v")))
    assert monitor.violations == []
    assert monitor.count("command", "bend_00") == 1


def test_flags_commands_outside_the_robot_limits() -> None:
    monitor = BusMonitor(ROBOT)
    monitor.on_message_received(
        message(2, encode_commands(1.6, 0, 1000, 50, 0, RANGES)[0].tobytes(), t=1.5)
    )
    monitor.on_message_received(
        message(2, encode_commands(0.0, 9.0, 1000, 50, 0, RANGES)[0].tobytes(), t=1.6)
    )
    monitor.on_message_received(
        message(2, encode_commands(0.0, 0, 1000, 50, 180, RANGES)[0].tobytes(), t=1.7)
    )
    monitor.on_message_received(
        message(1, encode_commands(6.0, 0, 1000, 50, 0, RANGES)[0].tobytes(), t=1.8)
    )  # twist: ±2π is fine
    assert len(monitor.violations) == 3
    assert monitor.violations[0].startswith("1.5000 bend_00: p_des +1.6")
    assert "v_des" in monitor.violations[1]
    assert "t_ff" in monitor.violations[2]


def test_works_as_a_listener_on_a_bus() -> None:
    with (
        can.Bus(interface="virtual", channel="monitor-test") as sender,
        can.Bus(interface="virtual", channel="monitor-test") as watcher,
    ):
        monitor = BusMonitor(ROBOT)
        notifier = can.Notifier(watcher, [monitor])
        try:
            for can_id in ROBOT.can_ids():
                sender.send(message(can_id, ENTER_MOTOR_MODE))
            deadline = time.monotonic() + 5.0
            while monitor.count("enter") < ROBOT.n_joints and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            notifier.stop()
        assert monitor.count("enter") == ROBOT.n_joints
