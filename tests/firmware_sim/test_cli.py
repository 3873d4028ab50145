from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from firmware_sim.cli import main

BIN = Path(sys.executable).parent


def test_help_teaches() -> None:
    result = subprocess.run(
        [str(BIN / "snakegait-fwsim"), "--help"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0
    for word in ("--plant", "--faults", "--monitor", "SIGTERM", "example:"):
        assert word in result.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robot", "nosuch"], "unknown robot 'nosuch'"),
        (["--robot", "eels", "--faults", "missing.toml"], "cannot read faults file"),
        (["--robot", "eels", "--telemetry", "t.jsonl"], "--telemetry needs --plant mujoco"),
        (["--robot", "eels", "--interface", "nosuchinterface"], "cannot open"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_bad_faults_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    faults = tmp_path / "f.toml"
    faults.write_text('[[fault]]\nkind = "drop_replies"\nfraction = 2\n')
    assert main(["--robot", "eels", "--faults", str(faults)]) == 2
    assert "fraction" in capsys.readouterr().err


def test_runs_in_real_time_and_stops_cleanly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    threads_before = threading.active_count()
    monitor = tmp_path / "bus.jsonl"
    code = main(
        [
            "--robot",
            "seels",
            "--interface",
            "virtual",
            "--channel",
            "cli-test",
            "--duration",
            "0.3",
            "--monitor",
            str(monitor),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "ready: 20 nodes of seels on virtual:cli-test, plant ideal at 1000 Hz" in out
    assert "stopped at t=0.3" in out
    assert monitor.exists()
    assert threading.active_count() == threads_before  # no thread left behind


def test_mujoco_plant_with_telemetry(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    telemetry = tmp_path / "truth.jsonl"
    code = main(
        [
            "--robot",
            "eels",
            "--plant",
            "mujoco",
            "--interface",
            "virtual",
            "--channel",
            "cli-mj",
            "--duration",
            "0.5",
            "--telemetry",
            str(telemetry),
        ]
    )
    assert code == 0
    samples = [json.loads(line) for line in telemetry.read_text().splitlines()]
    assert len(samples) >= 20
    assert {"t", "base_position", "centre_of_mass", "links"} <= set(samples[0])
    assert "plant mujoco at 500 Hz" in capsys.readouterr().out
