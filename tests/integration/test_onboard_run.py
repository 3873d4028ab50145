"""`snakegait-onboard run` in this process against firmware_sim in a process of its own, over the
``unixcan`` interface (real sockets between real processes): logs, exit codes, a lost bus.

Wall-clock runs: each asserts counts with a wide margin (the timing-test table: docs/testing.md)."""

from __future__ import annotations

import json
import os
import signal
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from firmware_sim.process import FirmwareProcess
from onboard.cli import apply_realtime_options, main
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from tests.certified import certify_by_hand


@pytest.fixture
def firmware(tmp_path: Path) -> Iterator[tuple[FirmwareProcess, str]]:
    """firmware_sim (ideal plant) in its own process, and the channel it carries."""
    channel = f"@run-{uuid.uuid4().hex}"
    process = FirmwareProcess(
        ["--robot", "eels", "--plant", "ideal", "--interface", "unixcan", "--channel", channel],
        log=tmp_path / "fwsim.log",
    )
    with process:
        yield process, channel


def _signed_gait(tmp_path: Path, gait_dict: dict[str, Any]) -> Path:
    key = generate_key()
    write_key_pair(key, tmp_path / "keys", "k")
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps(certify_by_hand(dict(gait_dict, ramp_in=0.3, ramp_out=0.3))))
    sign_gait(gait, key)
    return gait


def _run(tmp_path: Path, gait: Path, channel: str, seconds: float) -> int:
    return main(
        [
            "run",
            str(gait),
            "--keys",
            str(tmp_path / "keys"),
            "--robot",
            "eels",
            "--interface",
            "unixcan",
            "--channel",
            channel,
            "--duration",
            str(seconds),
            "--log-dir",
            str(tmp_path / "logs"),
        ]
    )


def test_run_writes_candump_and_event_logs(
    firmware: tuple[FirmwareProcess, str],
    tmp_path: Path,
    example_gait_dict: dict[str, Any],
    capsys: pytest.CaptureFixture[str],
) -> None:
    gait = _signed_gait(tmp_path, example_gait_dict)
    logs = tmp_path / "logs"
    previous = signal.getsignal(signal.SIGINT)
    code = _run(tmp_path, gait, firmware[1], 1.2)
    assert signal.getsignal(signal.SIGINT) is previous  # handed back: Ctrl-C works again
    out = capsys.readouterr().out
    assert code == 0, out
    assert "real-time options: none" in out
    assert "final state IDLE" in out
    assert "stopped: the gait's run is complete" in out
    candump = (logs / "can.log").read_text().splitlines()
    # candump -L lines: "(timestamp) channel ID#DATA" and python-can's T/R direction
    assert all(line.startswith("(") and "#" in line for line in candump)
    assert sum(" 000#" in line for line in candump) >= 20 * 150  # replies
    assert any("#FFFFFFFFFFFFFFFC T" in line for line in candump)  # enable, transmitted
    events = [json.loads(line) for line in (logs / "events.jsonl").read_text().splitlines()]
    kinds = {e["kind"] for e in events}
    assert {"lifecycle", "loop", "summary"} <= kinds
    assert events[-1]["kind"] == "summary"
    assert events[-1]["state"] == "IDLE"
    loops = [e for e in events if e["kind"] == "loop"]
    for loop in loops:
        assert 0.0 <= loop["period_error_p50_us"] <= loop["period_error_p99_us"]
        assert loop["period_error_p99_us"] <= loop["period_error_max_us"]


def test_realtime_options_are_reported() -> None:
    before = os.sched_getaffinity(0)
    try:
        assert apply_realtime_options(None, 0, False) == ["pinned to CPU 0"]
        assert "refused" in apply_realtime_options(None, 10_000, False)[0]
    finally:
        os.sched_setaffinity(0, before)
    assert apply_realtime_options(None, None, False)[0].startswith("real-time options: none")


def test_a_firmware_process_that_dies_mid_run_is_a_fault_with_its_reason(
    firmware: tuple[FirmwareProcess, str],
    tmp_path: Path,
    example_gait_dict: dict[str, Any],
    capsys: pytest.CaptureFixture[str],
) -> None:
    # firmware_sim carries the channel; killing it leaves the executor bus-off: the run must
    # take the safe stop (whatever of it the bus still takes), exit 1 and say why.  Which
    # check sees it first depends on how long the kernel takes to tear the dead process down
    # (its memory goes before its sockets close): bus-off, or the nodes' silence for the
    # stale-feedback limit (5 cycles).  Either is the fault of a lost bus; both are accepted.
    gait = _signed_gait(tmp_path, example_gait_dict)
    process, channel = firmware
    killer = threading.Timer(1.0, os.kill, (process.pid, signal.SIGKILL))
    killer.start()
    try:
        code = _run(tmp_path, gait, channel, 30.0)
    finally:
        killer.cancel()
    captured = capsys.readouterr()
    assert code == 1, captured.out
    lost_bus = "FAULT: CanOperationError" in captured.err and "bus off" in captured.err
    silent = "FAULT: stale feedback from" in captured.err
    assert lost_bus or silent, captured.err
    assert "Traceback" not in captured.err
    events = [json.loads(line) for line in (tmp_path / "logs" / "events.jsonl").open()]
    assert [e["kind"] for e in events][-2:] == ["fault", "summary"]
    assert events[-1]["state"] == "FAULT"
    assert ("bus off" if lost_bus else "stale feedback") in events[-1]["stopped"]
