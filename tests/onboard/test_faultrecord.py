"""After a FAULT, or a run that never ended, the daemon refuses to arm until acknowledged."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from onboard.cli import main
from onboard.faultrecord import RECORD, RunRecord, UnacknowledgedFaultError
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from tests.certified import certify_by_hand


def test_a_clean_end_leaves_no_record_and_a_fault_one_that_must_be_acknowledged(
    tmp_path: Path,
) -> None:
    record = RunRecord(tmp_path)
    assert record.check(acknowledge=False) is None
    record.running()
    record.clean()
    assert not (tmp_path / RECORD).exists()
    record.running()
    record.fault("stale feedback from bend_03")
    with pytest.raises(UnacknowledgedFaultError, match=r"ended in FAULT .*: stale feedback"):
        record.check(acknowledge=False)
    line = record.check(acknowledge=True)
    assert line is not None and "acknowledged" in line and "stale feedback" in line
    assert not (tmp_path / RECORD).exists()
    kept = list((tmp_path / "acknowledged").glob("last-run-*.json"))
    assert len(kept) == 1 and json.loads(kept[0].read_text())["state"] == "fault"
    assert record.check(acknowledge=False) is None


def test_a_run_that_never_ended_counts_as_a_fault(tmp_path: Path) -> None:
    (tmp_path / RECORD).write_text(
        '{"state": "running", "time": "2026-12-15T00:00:00+00:00", "pid": 1}'
    )
    with pytest.raises(UnacknowledgedFaultError, match=r"never ended \(killed, or the power went"):
        RunRecord(tmp_path).check(acknowledge=False)
    (tmp_path / RECORD).write_text("{broken")
    with pytest.raises(UnacknowledgedFaultError, match="cannot be read"):
        RunRecord(tmp_path).check(acknowledge=False)


def _gait(tmp_path: Path, example_gait_dict: dict[str, Any]) -> Path:
    key = generate_key()
    write_key_pair(key, tmp_path / "keys", "k")
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps(certify_by_hand(example_gait_dict)))
    sign_gait(gait, key)
    return gait


def test_run_refuses_to_arm_after_a_fault_until_acknowledged(
    tmp_path: Path, example_gait_dict: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    gait, logs = _gait(tmp_path, example_gait_dict), tmp_path / "logs"
    logs.mkdir()
    RunRecord(logs).fault("tracking error 0.61 rad on twist_02 for 10 cycles")
    argv = ["run", str(gait), "--keys", str(tmp_path / "keys"), "--robot", "eels"]
    # The bus named does not exist: a run that got past the record would fail to open it.
    argv += ["--interface", "nosuch", "--channel", "x", "--log-dir", str(logs)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "previous run ended in FAULT" in err and "--acknowledge-fault" in err
    assert "cannot open" not in err and err.count("\n") == 1  # refused before the bus
    assert (logs / RECORD).exists()
    assert main([*argv, "--acknowledge-fault"]) == 2
    captured = capsys.readouterr()
    assert "acknowledged: the previous run ended in FAULT" in captured.out
    assert "cannot open nosuch:x" in captured.err  # it went on, to the bus
    assert not (logs / RECORD).exists()
