"""The robot's own processes on real SocketCAN: snakegait-onboard run against snakegait-fwsim."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from shared.robot import description_hash, load_robot
from tests.certified import certify_by_hand

pytestmark = pytest.mark.vcan
BIN = Path(sys.executable).parent
# UML gives both processes one slow-syscall CPU, which stalls now and then for tens of ms (78 ms
# seen): a 25 Hz loop faulted on 5 overruns in a row in 2 of 6 runs of this file on 2026-12-20.
# These tests are about the processes' lifecycle, not the rate: 10 Hz, with the actuators'
# watchdog at 300 ms to match (3 periods, as 100 ms is 10 periods of the real 100 Hz loop).
SLOW_RATE_HZ = 10.0
WATCHDOG_MS = 300.0


def _slow_eels(folder: Path) -> Path:
    """EELS described at the slow command rate and watchdog above, in ``folder``: the executor
    runs only at its description's rate (the rate is part of what a certificate proves), so a
    slow loop is a description of its own, with a hash of its own that the test's gait names."""
    path = folder / "eels-slow.toml"
    if not path.exists():
        text = (Path(__file__).resolve().parents[2] / "shared/robots/eels.toml").read_text()
        assert "command_rate_hz = 100.0" in text
        assert "timeout_ms = 100.0" in text
        text = text.replace("command_rate_hz = 100.0", f"command_rate_hz = {SLOW_RATE_HZ}")
        path.write_text(text.replace("timeout_ms = 100.0", f"timeout_ms = {WATCHDOG_MS}"))
    return path


def _start_fwsim(channel: str, tmp_path: Path) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [
            str(BIN / "snakegait-fwsim"),
            "--robot",
            str(_slow_eels(tmp_path)),
            "--interface",
            "socketcan",
            "--channel",
            channel,
            "--monitor",
            str(tmp_path / "bus.jsonl"),
            # UML gives both processes one slow-syscall CPU: a 250 Hz plant and a slow
            # executor (SLOW_RATE_HZ) keep the closed loop in real time there.
            "--physics-hz",
            "250",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    assert "ready" in process.stdout.readline()
    return process


def _signed_gait(tmp_path: Path, data: dict[str, Any]) -> tuple[Path, Path]:
    key = generate_key()
    write_key_pair(key, tmp_path / "keys", "studio")
    (tmp_path / "keys" / "studio.key").unlink()
    path = tmp_path / "gait.json"
    robot = {"name": "eels", "description_hash": description_hash(load_robot(_slow_eels(tmp_path)))}
    data = dict(data, ramp_in=0.5, ramp_out=0.5, robot=robot)
    path.write_text(json.dumps(certify_by_hand(data)))
    sign_gait(path, key)
    return path, tmp_path / "keys"


def _onboard(gait: Path, keys: Path, channel: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            str(BIN / "snakegait-onboard"),
            "run",
            str(gait),
            "--keys",
            str(keys),
            "--robot",
            str(_slow_eels(gait.parent)),
            "--interface",
            "socketcan",
            "--channel",
            channel,
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_until_running(process: subprocess.Popen[str], timeout: float = 90.0) -> list[str]:
    """The onboard's output lines up to its RUNNING transition (or its end, or the timeout).
    Generous: under UML the first run of a file starts slowly (a cold start once took over
    20 s between the onboard's first line and its arming, 2026-12-20)."""
    assert process.stdout is not None
    deadline = time.monotonic() + timeout
    lines: list[str] = []
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        lines.append(line)
        if "-> RUNNING" in line or not line:
            break
    return lines


def _stop(process: subprocess.Popen[str]) -> str:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    out, _ = process.communicate(timeout=20)
    return out


def test_sigterm_ramps_out_and_exits_0(vcan0: str, tmp_path: Path, example_gait_dict) -> None:  # type: ignore[no-untyped-def]
    gait, keys = _signed_gait(tmp_path, example_gait_dict)
    fwsim = _start_fwsim(vcan0, tmp_path)
    try:
        onboard = _onboard(gait, keys, vcan0, "--duration", "30")
        lines = _wait_until_running(onboard)
        assert any("-> RUNNING" in line for line in lines), lines
        time.sleep(1.0)
        onboard.send_signal(signal.SIGTERM)
        out, err = onboard.communicate(timeout=20)
        assert onboard.returncode == 0, err
        assert "-> RAMP_OUT (stop requested)" in out
        assert "final state IDLE" in out
    finally:
        _stop(fwsim)
    kinds = [json.loads(line)["kind"] for line in (tmp_path / "bus.jsonl").read_text().splitlines()]
    assert kinds.count("exit") == 20
    assert "violation" not in kinds


def test_sigkill_leaves_the_actuators_to_their_watchdog(
    vcan0: str,
    tmp_path: Path,  # type: ignore[no-untyped-def]
    example_gait_dict,
) -> None:
    gait, keys = _signed_gait(tmp_path, example_gait_dict)
    fwsim = _start_fwsim(vcan0, tmp_path)
    try:
        onboard = _onboard(gait, keys, vcan0, "--duration", "30")
        _wait_until_running(onboard)
        time.sleep(0.5)
        onboard.kill()
        onboard.wait(timeout=10)
        time.sleep(1.0)  # 3 watchdog timeouts
    finally:
        summary = _stop(fwsim)
    # every node's last word in fwsim's exit summary: its watchdog took it to damping
    lines = [line for line in summary.splitlines() if "watchdog trips" in line]
    assert len(lines) == 20, summary
    ending = f"motor -> damping: no command for {WATCHDOG_MS:.0f} ms"
    assert all(line.endswith(ending) for line in lines)


def test_a_refused_gait_sends_nothing(vcan0: str, tmp_path: Path, example_gait_dict) -> None:  # type: ignore[no-untyped-def]
    gait, keys = _signed_gait(tmp_path, example_gait_dict)
    gait.write_text(gait.read_text().replace('"ramp_in": 0.5', '"ramp_in": 0.6'))
    fwsim = _start_fwsim(vcan0, tmp_path)
    try:
        onboard = _onboard(gait, keys, vcan0)
        _, err = onboard.communicate(timeout=20)
        assert onboard.returncode == 2
        assert "signature does not match" in err
        time.sleep(0.3)
    finally:
        _stop(fwsim)
    assert (tmp_path / "bus.jsonl").read_text() == ""
