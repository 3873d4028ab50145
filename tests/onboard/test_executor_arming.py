"""Arming takes the running path for replies, takes the safe stop itself, and starts the guards
inside the certified envelope.

Before: ``_arm`` parsed replies with its own copy of the code (no plausibility check, no
wrong-ID count, nothing in the CAN log), left the safe stop to its caller, and seeded the guards
with the measured pose, so a joint resting 0.15 rad past a margin was commanded outside the
envelope for the first ramp-in cycles.
"""

from __future__ import annotations

import copy
import json
from typing import Any

import can
import numpy as np
import pytest

from onboard.executor import Executor, FaultError, State
from onboard.guards import Envelope
from shared.gaitfile import parse_gait
from shared.mit import ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, MitRanges, decode_commands, encode_replies
from shared.robot import load_robot

ROBOT = load_robot("eels")
RANGES = MitRanges.for_robot(ROBOT)
ENVELOPE = Envelope.for_robot(ROBOT)


class PoseBus(can.BusABC):  # type: ignore[misc]
    """Answers every frame with an actuator's reply at ``pose[joint]``, which starts where it
    is given and then follows each command with gains (an ideal actuator); ``extra`` replies are
    delivered before the first answer (a stray node)."""

    def __init__(self, pose: np.ndarray, extra: list[bytes] | None = None) -> None:
        super().__init__(channel="pose")
        self.pose = pose
        self.sent: list[can.Message] = []
        self.inbox = [
            can.Message(arbitration_id=0, data=d, is_extended_id=False) for d in extra or []
        ]
        self.index = {can_id: i for i, can_id in enumerate(ROBOT.can_ids())}

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(copy.deepcopy(msg))
        joint = self.index[msg.arbitration_id]
        if len(msg.data) == 8 and bytes(msg.data) not in (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE):
            rows = np.zeros((ROBOT.n_joints, 8), dtype=np.uint8)
            rows[joint] = np.frombuffer(bytes(msg.data), np.uint8)
            command = decode_commands(rows, RANGES)
            if command.kp[joint] > 0:
                self.pose[joint] = command.p[joint]
        data = encode_replies(msg.arbitration_id, self.pose[joint], 0.0, 0.0, RANGES)[0]
        self.inbox.append(can.Message(arbitration_id=0, data=data.tobytes(), is_extended_id=False))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self.inbox.pop(0) if self.inbox else None), False


class LockStep:
    """A clock that only moves when the executor waits: no test here depends on wall time."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def wait(self, deadline: float) -> None:
        self.now = max(self.now, deadline)


def _executor(bus: PoseBus, gait: Any, **options: Any) -> Executor:
    clock = LockStep()
    return Executor(ROBOT, gait, bus, clock=clock, wait=clock.wait, **options)


def _gait(example: dict[str, Any]) -> Any:
    return parse_gait(json.dumps(dict(example, ramp_in=0.5, ramp_out=0.2)))


def _setpoints(bus: PoseBus) -> np.ndarray:
    """(cycle, joint) p_des of every command frame after arming's zero-gain frames."""
    n = ROBOT.n_joints
    specials = {ENTER_MOTOR_MODE, EXIT_MOTOR_MODE}
    frames = [bytes(m.data) for m in bus.sent if bytes(m.data) not in specials][n:]
    rows = np.frombuffer(b"".join(frames), dtype=np.uint8).reshape(-1, n, 8)
    commands = [decode_commands(cycle, RANGES) for cycle in rows]
    # The safe stop's damping frames have kp 0.
    return np.array([c.p for c in commands if np.all(c.kp > 0)])


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_joint_past_a_margin_is_commanded_inside_from_the_first_cycle(
    example_gait_dict: dict[str, Any], side: str
) -> None:
    pose = np.zeros(ROBOT.n_joints)
    bend = ROBOT.joint_names.index("bend_03")
    # A second bend, not a twist: a twist measured past its margin is windup, a fault of its own.
    other = ROBOT.joint_names.index("bend_07")
    sign, limit = (-1.0, ENVELOPE.lower) if side == "lower" else (1.0, ENVELOPE.upper)
    pose[bend] = limit[bend] + sign * 0.15  # 0.15 rad past the margin: inside the stops
    pose[other] = limit[other] + sign * 0.15
    events: list[str] = []
    bus = PoseBus(pose)
    executor = _executor(
        bus, _gait(example_gait_dict), on_event=lambda kind, line: events.append(line)
    )
    executor.arm()
    assert executor.state == State.ARMED
    np.testing.assert_allclose(executor.measured, pose, atol=2e-3)  # the reply as measured
    executor.run(duration=0.5)
    sent = _setpoints(bus)
    assert sent.shape[0] > 50
    # MIT quantisation: one LSB of the 16-bit position field (25 rad / 65535).
    lsb = 25.0 / 65535
    assert np.all(sent >= ENVELOPE.lower - lsb), sent.min(axis=0) - ENVELOPE.lower
    assert np.all(sent <= ENVELOPE.upper + lsb), ENVELOPE.upper - sent.max(axis=0)
    np.testing.assert_allclose(sent[0, [bend, other]], limit[[bend, other]], atol=lsb)
    assert any("outside the envelope" in line and "bend_03" in line for line in events)


def test_arming_counts_wrong_ids_and_logs_every_frame(example_gait_dict: dict[str, Any]) -> None:
    stray = encode_replies(77, 0.0, 0.0, 0.0, RANGES)[0].tobytes()  # no such node
    frames: list[tuple[int, bytes, bool]] = []
    bus = PoseBus(np.zeros(ROBOT.n_joints), extra=[stray])
    executor = _executor(
        bus,
        _gait(example_gait_dict),
        frame_sink=lambda t, can_id, data, received: frames.append((can_id, data, received)),
    )
    executor.arm()
    assert executor.stats.wrong_id_replies == 1
    received = [data for _, data, was_received in frames if was_received]
    assert stray in received
    assert len(received) >= ROBOT.n_joints + 1  # every node's reply, and the stray one


def test_an_implausible_reply_while_arming_faults_and_stops_safely(
    example_gait_dict: dict[str, Any],
) -> None:
    pose = np.zeros(ROBOT.n_joints)
    bend = ROBOT.joint_names.index("bend_01")
    pose[bend] = ROBOT.position_limits()[1][bend] + 0.5  # 0.5 rad past the stop: a bad sensor
    bus = PoseBus(pose)
    executor = _executor(bus, _gait(example_gait_dict))
    with pytest.raises(FaultError, match=r"bend_01 reports .* beyond its stops"):
        executor.arm()
    assert executor.state == State.FAULT  # arm() took the safe stop itself
    assert [bytes(m.data) for m in bus.sent[-ROBOT.n_joints :]] == [
        EXIT_MOTOR_MODE
    ] * ROBOT.n_joints


def test_compute_is_defined_before_run(example_gait_dict: dict[str, Any]) -> None:
    # benchmarks/onboard_speed.py times compute() alone: it crashed on `_ramp_start`, first set
    # in run().
    executor = Executor(ROBOT, _gait(example_gait_dict), PoseBus(np.zeros(ROBOT.n_joints)))
    frames = executor.compute(0.1, 0.1, State.RAMP_IN)
    assert frames.shape == (ROBOT.n_joints, 8)
