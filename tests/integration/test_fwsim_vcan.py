"""snakegait-fwsim as a process on real SocketCAN, driven by a scripted host over vcan0."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

from shared.mit import ENTER_MOTOR_MODE, MitRanges, decode_replies, encode_commands
from shared.robot import load_robot

pytestmark = pytest.mark.vcan
BIN = Path(sys.executable).parent


def test_fwsim_answers_a_host_on_vcan_and_stops_on_sigterm(vcan0: str, tmp_path: Path) -> None:
    robot = load_robot("eels")
    ranges = MitRanges.for_robot(robot)
    monitor = tmp_path / "bus.jsonl"
    process = subprocess.Popen(
        [
            str(BIN / "snakegait-fwsim"),
            "--robot",
            "eels",
            "--plant",
            "ideal",
            "--interface",
            "socketcan",
            "--channel",
            vcan0,
            "--monitor",
            str(monitor),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        assert "ready: 20 nodes of eels" in process.stdout.readline()
        with can.Bus(interface="socketcan", channel=vcan0) as host:
            for can_id in robot.can_ids():
                host.send(
                    can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
                )
            replies: list[can.Message] = []
            deadline = time.monotonic() + 5.0
            while len(replies) < robot.n_joints and time.monotonic() < deadline:
                message = host.recv(timeout=0.5)
                if message is not None and message.arbitration_id == robot.host_can_id:
                    replies.append(message)
            assert len(replies) == robot.n_joints
            sent, received = 0, 0
            positions = np.zeros(robot.n_joints)
            for cycle in range(100):  # 1 s of 100 Hz commands: a slow sine
                target = 0.3 * math.sin(2 * math.pi * 0.5 * cycle / 100)
                frames = encode_commands(target, 0, robot.control.kp, robot.control.kd, 0, ranges)
                for can_id, frame in zip(robot.can_ids(), frames, strict=True):
                    host.send(
                        can.Message(
                            arbitration_id=can_id, data=frame.tobytes(), is_extended_id=False
                        )
                    )
                    sent += 1
                cycle_end = time.monotonic() + 0.01
                while (remaining := cycle_end - time.monotonic()) > 0:
                    message = host.recv(timeout=remaining)
                    if message is not None and message.arbitration_id == robot.host_can_id:
                        received += 1
                        reply = decode_replies(bytes(message.data), ranges)
                        positions[robot.can_ids().index(int(reply.actuator_id[0]))] = reply.p[0]
            # Completeness, not latency: a loaded machine may leave the simulator behind.
            deadline = time.monotonic() + 15.0
            while received < sent and time.monotonic() < deadline:
                message = host.recv(timeout=0.5)
                if message is not None:
                    received += message.arbitration_id == robot.host_can_id
        assert received == sent  # every command answered (the real firmware's behaviour)
        assert np.all(np.abs(positions) < 0.35)
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
        assert "stopped at" in process.stdout.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    kinds = [json.loads(line)["kind"] for line in monitor.read_text().splitlines()]
    assert kinds.count("enter") == 20
    assert kinds.count("command") == 2000
    assert kinds.count("reply") == 2020


def test_faults_file_on_vcan_drops_replies_of_one_node(vcan0: str, tmp_path: Path) -> None:
    faults = tmp_path / "faults.toml"
    faults.write_text('seed = 2\n[[fault]]\nkind = "drop_replies"\nnodes = [7]\nfraction = 1.0\n')
    robot = load_robot("seels")
    process = subprocess.Popen(
        [
            str(BIN / "snakegait-fwsim"),
            "--robot",
            "seels",
            "--interface",
            "socketcan",
            "--channel",
            vcan0,
            "--faults",
            str(faults),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        assert "ready" in process.stdout.readline()
        heard: set[int] = set()
        with can.Bus(interface="socketcan", channel=vcan0) as host:
            for can_id in robot.can_ids():
                host.send(
                    can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
                )
            deadline = time.monotonic() + 5.0
            while len(heard) < robot.n_joints - 1 and time.monotonic() < deadline:
                message = host.recv(timeout=0.5)
                if message is not None:
                    heard.add(message.data[0])
            time.sleep(0.2)
            while (message := host.recv(timeout=0.1)) is not None:
                heard.add(message.data[0])
        assert heard == set(robot.can_ids()) - {7}
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
