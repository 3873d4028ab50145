"""`snakegait-onboard run` in one process against firmware_sim on a virtual bus: logs and exit."""

from __future__ import annotations

import json
import os
import threading
import uuid
from pathlib import Path
from typing import Any

import can
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants import IdealPlant
from onboard.cli import apply_realtime_options, main
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from shared.robot import load_robot

from ..onboard.test_verify import certify_by_hand


@pytest.fixture
def firmware():  # type: ignore[no-untyped-def]
    channel = f"run-{uuid.uuid4()}"
    robot = load_robot("eels")
    bus = can.Bus(interface="virtual", channel=channel)
    sim = FirmwareSim(robot, bus, IdealPlant(robot))
    stop = threading.Event()
    thread = threading.Thread(target=sim.run_realtime, args=(stop,))
    thread.start()
    yield channel
    stop.set()
    thread.join(timeout=5)
    bus.shutdown()


def test_run_writes_candump_and_event_logs(  # type: ignore[no-untyped-def]
    firmware, tmp_path: Path, example_gait_dict: dict[str, Any], capsys
) -> None:
    key = generate_key()
    write_key_pair(key, tmp_path / "keys", "k")
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps(certify_by_hand(dict(example_gait_dict, ramp_in=0.3, ramp_out=0.3))))
    sign_gait(gait, key)
    logs = tmp_path / "logs"
    code = main(
        [
            "run",
            str(gait),
            "--keys",
            str(tmp_path / "keys"),
            "--robot",
            "eels",
            "--interface",
            "virtual",
            "--channel",
            firmware,
            "--duration",
            "1.2",
            "--log-dir",
            str(logs),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "real-time options: none" in out
    assert "final state IDLE" in out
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
