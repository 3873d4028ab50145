"""Fixtures of the studio tests."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from studio.view.recording import rerun_command


@pytest.fixture
def quiet_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Nothing of rerun's (analytics config included) lands in the real home directory."""
    home = tmp_path / "home"
    home.mkdir()
    for name, value in {
        "HOME": home,
        "XDG_CONFIG_HOME": home / ".config",
        "XDG_DATA_HOME": home / ".local" / "share",
        "XDG_CACHE_HOME": home / ".cache",
    }.items():
        monkeypatch.setenv(name, str(value))
    subprocess.run([rerun_command(), "analytics", "disable"], check=False, capture_output=True)
    return {"HOME": str(home)}
