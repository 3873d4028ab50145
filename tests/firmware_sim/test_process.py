"""firmware_sim in a process of its own: started, awaited, always ended — even if its owner dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

from firmware_sim.process import FirmwareProcess, FirmwareProcessError

IDEAL = ["--robot", "eels", "--plant", "ideal", "--interface", "unixcan"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = open(f"/proc/{pid}/stat").read().split()[2]  # noqa: SIM115
    return status != "Z"


def test_it_starts_says_ready_and_is_always_ended() -> None:
    with FirmwareProcess([*IDEAL, "--channel", f"@p-{uuid.uuid4().hex}"]) as firmware:
        assert firmware.running
        assert any(": ready: 20 nodes of eels" in line for line in firmware.lines)
    assert not firmware.running and firmware.returncode == 0
    assert any("stopped at t=" in line for line in firmware.lines)


def test_a_firmware_that_cannot_start_is_a_clear_error() -> None:
    with pytest.raises(FirmwareProcessError, match="exited before it was ready"):
        FirmwareProcess(["--robot", "nosuch"]).start()


def test_it_stops_by_itself_when_its_owner_is_killed() -> None:
    owner = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from firmware_sim.process import FirmwareProcess\n"
            f"f = FirmwareProcess({[*IDEAL, '--channel', '@p-' + uuid.uuid4().hex]!r})\n"
            "f.start()\n"
            "print(f.pid, flush=True)\n"
            "time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert owner.stdout is not None
    pid = int(owner.stdout.readline())
    assert _alive(pid)
    os.kill(owner.pid, signal.SIGKILL)  # no chance to end it
    owner.wait()
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid), "firmware_sim outlived its killed owner"
