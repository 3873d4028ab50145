"""firmware_sim in a process of its own, as real actuators never share the executor's CPU.

:class:`FirmwareProcess` starts ``python -m firmware_sim`` with the given arguments, waits (with
a timeout) for its ready line, copies everything it prints to a log, and always ends it: SIGTERM,
then SIGKILL if it has not exited within :data:`STOP_TIMEOUT`.  It runs in a session of its own,
so a Ctrl-C at the terminal reaches the executor (which ramps out) but not the simulated
actuators it is still talking to; the owner ends them afterwards.  ``nice`` < 0 (a niceness)
asks the kernel to favour it (allowed as root): simulated actuators stand in for hardware, which
never stalls because the workstation is busy; where it is refused the process runs at the
default priority and :attr:`FirmwareProcess.niceness` says so.  Used by the demo, the tests and
the benchmarks.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from shared.errors import SnakegaitError

READY_TIMEOUT = 60.0  # s: a cold start imports mujoco and compiles the model
STOP_TIMEOUT = 10.0  # s after SIGTERM before SIGKILL


def _renice(pid: int, nice: int) -> int | None:
    """Set the niceness of the just-started ``pid`` (its threads, all started later, inherit
    it); returns the niceness it has, or None if it cannot be read.

    It leads a session of its own, and with the kernel's autogroup scheduling a session's
    processes share one group's CPU: a process's niceness then only counts inside its group.
    So the group's niceness is set too (``/proc/PID/autogroup``; its group holds it alone)."""
    if nice:
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, pid, nice)
        with contextlib.suppress(OSError):
            Path(f"/proc/{pid}/autogroup").write_text(f"{nice}\n")
    try:
        return os.getpriority(os.PRIO_PROCESS, pid)
    except OSError:
        return None


class FirmwareProcessError(SnakegaitError):
    """firmware_sim did not start (the message carries the end of what it printed)."""


class FirmwareProcess:
    """``snakegait-fwsim ARGS`` in its own process; a context manager that always ends it."""

    def __init__(
        self,
        args: Sequence[str],
        log: Path | None = None,
        ready_timeout: float = READY_TIMEOUT,
        nice: int = 0,
        cpus: set[int] | None = None,
    ) -> None:
        # It stops by itself if its owner dies without ending it (SIGKILL, a killed test).
        self.args = [sys.executable, "-m", "firmware_sim", "--stop-with-parent", *args]
        self.log_path = log
        self.ready_timeout = ready_timeout
        self.nice = nice
        self.cpus = cpus  # pinned to these CPUs (None: wherever the kernel likes)
        self.niceness: int | None = None  # what the kernel granted, once started
        self.lines: list[str] = []  # everything it printed, stdout and stderr, in order
        self.returncode: int | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._copier: threading.Thread | None = None
        self._log: IO[str] | None = None
        self._lock = threading.Lock()

    @property
    def pid(self) -> int:
        if self._process is None:
            raise RuntimeError("firmware_sim is not started")
        return self._process.pid

    def start(self) -> str:
        """Start it and wait for its ready line (returned); raises FirmwareProcessError when it
        exits first or says nothing ready within ``ready_timeout`` s (it is then ended)."""
        if self.log_path is not None:
            self._log = self.log_path.open("w", encoding="utf-8")
        self._process = subprocess.Popen(
            self.args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.niceness = _renice(self._process.pid, self.nice)
        if self.cpus is not None:  # before it starts its threads, which inherit it
            os.sched_setaffinity(self._process.pid, self.cpus)
        pipe = self._process.stdout
        if pipe is None:  # pragma: no cover - Popen with PIPE always has one
            raise FirmwareProcessError("firmware_sim has no output pipe")
        try:
            ready = self._wait_ready(pipe)
        except BaseException:
            self.stop()
            raise
        self._copier = threading.Thread(target=self._copy, args=(pipe,), daemon=True)
        self._copier.start()
        return ready

    def _keep(self, line: str) -> None:
        with self._lock:
            self.lines.append(line)
            if self._log is not None:
                self._log.write(line + "\n")
                self._log.flush()

    def _wait_ready(self, pipe: IO[bytes]) -> str:
        deadline = time.monotonic() + self.ready_timeout
        pending = b""
        with selectors.DefaultSelector() as selector:
            selector.register(pipe, selectors.EVENT_READ)
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise FirmwareProcessError(
                        f"firmware_sim printed no ready line in {self.ready_timeout:.0f} s"
                        + self._tail()
                    )
                if not selector.select(timeout=left):
                    continue
                chunk = os.read(pipe.fileno(), 65536)
                if not chunk:
                    raise FirmwareProcessError(
                        "firmware_sim exited before it was ready" + self._tail()
                    )
                pending += chunk
                *complete, pending = pending.split(b"\n")
                for raw in complete:
                    line = raw.decode(errors="replace")
                    self._keep(line)
                    if ": ready: " in line:
                        if pending:
                            self._keep(pending.decode(errors="replace"))
                        return line

    def _tail(self) -> str:
        with self._lock:
            tail = self.lines[-5:]
        return (":\n  " + "\n  ".join(tail)) if tail else ""

    def _copy(self, pipe: IO[bytes]) -> None:
        for raw in iter(pipe.readline, b""):
            self._keep(raw.decode(errors="replace").rstrip("\n"))

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def stop(self) -> int:
        """SIGTERM, then SIGKILL after :data:`STOP_TIMEOUT` s; returns its exit code.
        Idempotent."""
        process = self._process
        if process is None:
            return 0
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if self._copier is not None:
            self._copier.join(timeout=STOP_TIMEOUT)
        if process.stdout is not None:
            process.stdout.close()
        if self._log is not None:
            with self._lock:
                self._log.close()
                self._log = None
        self.returncode = process.returncode
        return process.returncode

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
