"""`snakegait-studio` tells a refusal from a bug: a refusal (a studio.errors class, a contract's
error, an OSError) is one line and exit 2; anything else shows its traceback and exits 1.

Before, every ValueError was one line and exit 2, so a bug looked like a user's mistake."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from shared.errors import SnakegaitError
from studio.cli.app import main
from studio.errors import ConfigError, FitError, StudioError

BUG = """
import sys
import studio.cli.app as app
def broken(args):
    raise ValueError("an internal invariant broke")
app.HANDLERS["robot"] = broken
sys.exit(app.main(["robot", "eels"]))
"""


def test_a_bug_shows_its_traceback_and_exits_1() -> None:
    done = subprocess.run(
        [sys.executable, "-c", BUG], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 1
    assert "Traceback" in done.stderr
    assert "ValueError: an internal invariant broke" in done.stderr


def test_a_bad_config_is_a_one_line_refusal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text("[env\ncorridor = 3\n")  # not TOML
    code = main(["train", "--robot", "eels", "--config", str(config), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "not a TOML config" in err


def test_a_file_that_is_not_a_rollout_is_a_one_line_refusal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip archive")
    code = main(["fit", str(junk), "--out", str(tmp_path / "g.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "not a rollout file" in err


def test_the_refusals_are_snakegait_errors_and_value_errors() -> None:
    for cls in (StudioError, ConfigError, FitError):
        assert issubclass(cls, SnakegaitError) and issubclass(cls, ValueError)
