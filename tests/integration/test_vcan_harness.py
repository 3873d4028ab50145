"""The vcan harness itself: exit status passes through, and a promised vcan cannot be skipped."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "tools" / "vcan" / "run.py"
sys.path.insert(0, str(HARNESS.parent))
from run import find_uml, host_has_vcan  # noqa: E402

sys.path.pop(0)

needs_vcan_somehow = pytest.mark.skipif(
    not host_has_vcan() and find_uml() is None,
    reason="neither AF_CAN nor User-Mode Linux here (apt-get install user-mode-linux kmod)",
)


@needs_vcan_somehow
def test_harness_gives_vcan0_and_vcan1_and_passes_the_exit_status_through() -> None:
    if shutil.which("ip") is None:
        pytest.skip("iproute2 is not installed")
    script = (
        "ip link show vcan0 | grep -q 'mtu 72' && ip link show vcan1 | grep -q UP && "
        'test "$SNAKEGAIT_VCAN" = required && exit 7'
    )
    result = subprocess.run(
        [sys.executable, str(HARNESS), "--timeout", "120", "--", "sh", "-c", script],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
        timeout=180,
    )
    assert result.returncode == 7, result.stdout + result.stderr


@pytest.mark.skipif(host_has_vcan(), reason="this host has vcan0, so nothing can be missing")
def test_a_promised_vcan_that_is_missing_fails_instead_of_skipping() -> None:
    env = dict(os.environ, SNAKEGAIT_VCAN="required")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-m",
            "vcan",
            "-p",
            "no:cacheprovider",
            "--color=no",
            str(REPO / "tests" / "integration" / "test_vcan_bus.py"),
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert result.returncode == 1, result.stdout
    assert "the vcan harness promised vcan0" in result.stdout
    assert "skipped" not in result.stdout.splitlines()[-1]
