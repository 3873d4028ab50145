"""Run logs: the CAN log's and the events' segments are capped in number and read back whole, in
order."""

from __future__ import annotations

from pathlib import Path

from onboard.logs import RunLog, can_log_segments, event_segments, read_can_log, read_events


def _write_frames(directory: Path, count: int, max_bytes: int, backups: int) -> None:
    log = RunLog(directory, channel="can0", max_bytes=max_bytes, backups=backups)
    for index in range(count):
        log.frame(
            1000.0 + index * 0.01, 0x001 + index % 20, index.to_bytes(8, "big"), index % 2 == 1
        )
    log.close()


def test_a_short_log_is_one_segment_read_with_its_directions(tmp_path: Path) -> None:
    _write_frames(tmp_path, 50, max_bytes=10_000_000, backups=3)
    assert can_log_segments(tmp_path) == [tmp_path / "can.log"]
    frames = list(read_can_log(tmp_path))
    assert [int.from_bytes(m.data, "big") for m in frames] == list(range(50))
    assert [m.is_rx for m in frames] == [i % 2 == 1 for i in range(50)]
    assert frames[3].timestamp == 1000.03


def test_rotation_keeps_at_most_backups_old_segments_and_reading_spans_them(
    tmp_path: Path,
) -> None:
    # ~50 bytes a line: 4 kB segments roll over every ~80 frames; 2,000 frames make ~25.
    _write_frames(tmp_path, 2000, max_bytes=4000, backups=3)
    segments = can_log_segments(tmp_path)
    assert segments[-1] == tmp_path / "can.log"
    assert len(segments) == 4  # three rotated + the current one: the rest were deleted
    total = sum(p.stat().st_size for p in tmp_path.glob("can*.log"))
    assert total <= 4 * 4000 + 200
    numbers = [int.from_bytes(m.data, "big") for m in read_can_log(tmp_path)]
    # The newest frames, all of them, in order, ending with the last one written.
    assert numbers == list(range(numbers[0], 2000))
    assert numbers[0] > 0


def test_no_log_reads_as_no_frames(tmp_path: Path) -> None:
    assert can_log_segments(tmp_path) == []
    assert list(read_can_log(tmp_path)) == []


def test_rotated_events_are_read_whole_and_in_order(tmp_path: Path) -> None:
    log = RunLog(tmp_path, channel="can0", max_bytes=2000, backups=20)
    for index in range(300):  # ~60 bytes an event: ~9 segments of 2 kB
        log.event("loop", index=index)
    log.close()
    segments = event_segments(tmp_path)
    assert segments[-1] == tmp_path / "events.jsonl"
    assert len(segments) > 5
    assert segments[0].name == f"events.jsonl.{len(segments) - 1}"  # the oldest first
    events = read_events(tmp_path)
    assert [e["index"] for e in events] == list(range(300))
    assert {e["kind"] for e in events} == {"loop"}


def test_backups_cap_the_events_and_reading_keeps_the_newest(tmp_path: Path) -> None:
    log = RunLog(tmp_path, channel="can0", max_bytes=2000, backups=2)
    for index in range(300):
        log.event("loop", index=index)
    log.close()
    assert [p.name for p in event_segments(tmp_path)] == [
        "events.jsonl.2",
        "events.jsonl.1",
        "events.jsonl",
    ]
    numbers = [e["index"] for e in read_events(tmp_path)]
    assert numbers == list(range(numbers[0], 300)) and numbers[0] > 0


def test_no_events_log_reads_as_no_events(tmp_path: Path) -> None:
    assert event_segments(tmp_path) == [] and read_events(tmp_path) == []
