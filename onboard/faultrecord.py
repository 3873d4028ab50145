"""The record of how the last run ended, so a robot never re-arms into a fault unseen.

In ``--log-dir DIR`` the daemon keeps ``DIR/last-run.json``: written ``running`` before it arms,
replaced by ``fault`` (time, reason) when a run ends in FAULT, removed when a run ends cleanly.
A run that finds it — a FAULT, or ``running`` left by a process that was killed or lost power —
refuses to arm until the operator acknowledges it (``--acknowledge-fault``), which moves it to
``DIR/acknowledged/last-run-<time>.json`` and says so.  Without ``--log-dir`` there is no record
(ad-hoc bench runs); the systemd unit always passes one.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shared.errors import SnakegaitError

RECORD = "last-run.json"


class UnacknowledgedFaultError(SnakegaitError):
    """The previous run ended in FAULT (or never ended); the message says how to go on."""


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _write(path: Path, content: dict[str, Any]) -> None:
    temporary = path.with_suffix(".tmp")
    temporary.write_text(json.dumps(content) + "\n", encoding="utf-8")
    os.replace(temporary, path)  # never a half-written record


@dataclass
class RunRecord:
    directory: Path

    @property
    def path(self) -> Path:
        return self.directory / RECORD

    def check(self, acknowledge: bool) -> str | None:
        """Before arming: raise UnacknowledgedFaultError if the last run did not end cleanly and
        ``acknowledge`` is false; with it, move the record aside and return a line saying so."""
        if not self.path.exists():
            return None
        try:
            previous = json.loads(self.path.read_text(encoding="utf-8"))
            what = (
                f"ended in FAULT at {previous['time']}: {previous['reason']}"
                if previous.get("state") == "fault"
                else f"started at {previous['time']} (pid {previous.get('pid')}) and never ended "
                "(killed, or the power went)"
            )
        except (OSError, ValueError, KeyError, TypeError):
            what = "left a record that cannot be read"
        if not acknowledge:
            raise UnacknowledgedFaultError(
                f"the previous run {what}; record {self.path}. Inspect it and the actuators, "
                "then run again with --acknowledge-fault"
            )
        aside = self.directory / "acknowledged"
        aside.mkdir(exist_ok=True)
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        target = aside / f"last-run-{stamp}.json"
        os.replace(self.path, target)
        return f"acknowledged: the previous run {what} (record moved to {target})"

    def running(self) -> None:
        _write(self.path, {"state": "running", "time": _now(), "pid": os.getpid()})

    def fault(self, reason: str) -> None:
        _write(self.path, {"state": "fault", "time": _now(), "pid": os.getpid(), "reason": reason})

    def clean(self) -> None:
        self.path.unlink(missing_ok=True)
