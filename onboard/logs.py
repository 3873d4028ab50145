"""Run logs, written by a thread so that the control loop never waits on the disk.

``--log-dir DIR`` gets ``can.log`` (every frame sent and received, candump format via
python-can's rotating logger, so ``candump``/``canplayer``/cantools read it) and
``events.jsonl`` (lifecycle changes, clamps, faults, overruns, per-second loop statistics).  Both
rotate at ``max_bytes`` (``can.log`` by python-can's naming, ``can_<time>_#NNN.log``;
``events.jsonl`` to ``.1`` … ``.N``) and keep ``backups`` old segments each, so a log directory
holds at most ``2 × (backups + 1) × max_bytes``.  :func:`can_log_segments` lists the CAN log's
segments oldest first and :func:`read_can_log` reads them all in order with python-can's own
candump reader; :func:`event_segments` and :func:`read_events` do the same for the events (the
one reader of ``events.jsonl``: the studio's demo and views read the whole run through it, not
only its newest segment).  The hot path only puts a small tuple on a queue; a full queue drops
(and counts) rather than blocks.
"""

from __future__ import annotations

import json
import queue
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can

_STOP = object()
_SEGMENT = re.compile(r"^can_.*_#(\d+)\.log$")


def can_log_segments(directory: str | Path) -> list[Path]:
    """The CAN log's files in ``directory``, oldest first: the rotated segments by their
    rollover number, then the current ``can.log`` (if any)."""
    directory = Path(directory)
    rotated = sorted(
        (int(match.group(1)), path)
        for path in directory.glob("can_*_#*.log")
        if (match := _SEGMENT.match(path.name))
    )
    current = directory / "can.log"
    return [path for _, path in rotated] + ([current] if current.exists() else [])


def event_segments(directory: str | Path) -> list[Path]:
    """The events' files in ``directory``, oldest first: ``events.jsonl.N`` … ``.1``, then the
    current ``events.jsonl`` (if any)."""
    directory = Path(directory)
    rotated = sorted(
        (int(path.name.rsplit(".", 1)[1]), path)
        for path in directory.glob("events.jsonl.*")
        if path.name.rsplit(".", 1)[1].isdigit()
    )
    current = directory / "events.jsonl"
    return [path for _, path in reversed(rotated)] + ([current] if current.exists() else [])


def read_events(directory: str | Path) -> list[dict[str, Any]]:
    """Every event of the run logged in ``directory`` (``time``, ``kind`` and its fields), all
    segments in order; [] when there is no events log."""
    events: list[dict[str, Any]] = []
    for path in event_segments(directory):
        with path.open(encoding="utf-8") as lines:
            events.extend(json.loads(line) for line in lines if line.strip())
    return events


def read_can_log(directory: str | Path) -> Iterator[can.Message]:
    """Every frame of the CAN log in ``directory``, all segments in order (python-can's
    :class:`can.CanutilsLogReader`; ``is_rx`` from the candump direction, T or R)."""
    for path in can_log_segments(directory):
        yield from can.CanutilsLogReader(path)


class RunLog:
    def __init__(
        self,
        directory: str | Path,
        channel: str = "can0",
        max_bytes: int = 20 * 1024 * 1024,
        backups: int = 5,
        queue_size: int = 100_000,
    ) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.channel = channel
        self.max_bytes = max_bytes
        self.backups = backups
        self.dropped = 0
        self._rollovers = 0
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._can = can.SizedRotatingLogger(
            base_filename=str(self.directory / "can.log"), max_bytes=max_bytes
        )
        self._events_path = self.directory / "events.jsonl"
        self._events = self._events_path.open("a", encoding="utf-8")
        self._thread = threading.Thread(target=self._write, name="snakegait-log", daemon=True)
        self._thread.start()

    # --- called from the control loop --------------------------------------------------------

    def _put(self, item: Any) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def frame(self, timestamp: float, arbitration_id: int, data: bytes, received: bool) -> None:
        self._put(("frame", timestamp, arbitration_id, data, received))

    def event(self, kind: str, **fields: Any) -> None:
        self._put(("event", time.time(), kind, fields))

    # --- the writer thread -------------------------------------------------------------------

    def _write(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if item[0] == "frame":
                _, timestamp, arbitration_id, data, received = item
                self._can.on_message_received(
                    can.Message(
                        timestamp=timestamp,
                        arbitration_id=arbitration_id,
                        data=data,
                        is_extended_id=False,
                        is_rx=received,
                        channel=self.channel,
                    )
                )
                if self._can.rollover_count != self._rollovers:
                    self._rollovers = self._can.rollover_count
                    self._prune_can_log()
            else:
                _, wall, kind, fields = item
                self._events.write(json.dumps({"time": wall, "kind": kind, **fields}) + "\n")
                self._events.flush()
                self._rotate_events()

    def _prune_can_log(self) -> None:
        """Keep the newest ``backups`` rotated CAN log segments; delete the older ones."""
        rotated = can_log_segments(self.directory)[:-1]  # the current can.log last
        for old in rotated[: max(0, len(rotated) - self.backups)]:
            old.unlink(missing_ok=True)

    def _rotate_events(self) -> None:
        if self._events.tell() < self.max_bytes:
            return
        self._events.close()
        for index in range(self.backups - 1, 0, -1):
            older = self._events_path.with_name(f"events.jsonl.{index}")
            if older.exists():
                older.replace(self._events_path.with_name(f"events.jsonl.{index + 1}"))
        self._events_path.replace(self._events_path.with_name("events.jsonl.1"))
        self._events = self._events_path.open("a", encoding="utf-8")

    def close(self) -> None:
        """Write out everything queued, then close the files (idempotent)."""
        if self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join(timeout=10)
        self._can.stop()
        if not self._events.closed:
            self._events.close()
