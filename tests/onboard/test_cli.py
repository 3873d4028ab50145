from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from onboard.cli import main

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    "argv",
    [[str(BIN / "snakegait-onboard"), "--help"], [sys.executable, "-m", "onboard", "--help"]],
)
def test_help_works_from_the_console_script_and_module(argv: list[str]) -> None:
    result = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert "usage: snakegait-onboard" in result.stdout
    assert "robot" in result.stdout


def test_robot_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "eels"]) == 0
    out = capsys.readouterr().out
    assert "twist_00" in out and "bend_09" in out
    assert "sha256:" in out


def test_bad_robot_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robot", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "unknown robot 'no_such_robot'" in err


@pytest.mark.parametrize(
    ("flag", "value"), [("--rate-hz", "0"), ("--spin-us", "-5"), ("--rate-hz", "200")]
)
def test_bad_loop_settings_are_refused_before_anything_opens(
    flag: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # No gait file, no keys, no bus exist here: the settings are checked first.
    argv = ["run", str(tmp_path / "gait.json"), "--keys", str(tmp_path), "--robot", "eels"]
    assert main([*argv, "--interface", "virtual", flag, value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert ("rate" if flag == "--rate-hz" else "spin") in err
