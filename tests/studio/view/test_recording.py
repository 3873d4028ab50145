"""studio.view.recording: recordings of a rollout and of onboard logs, read back with rerun's own
reader."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from onboard.logs import RunLog, event_segments
from shared.mit import MitRanges, encode_commands, encode_replies
from shared.robot import load_robot
from studio.cli.app import main as studio_main
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import RandomisationConfig
from studio.task.rollout import load_rollout, record_rollout, save_rollout
from studio.task.scripted import handmade_policy
from studio.view.recording import _hold_last, load_run, rerun_command

pytestmark = pytest.mark.usefixtures("quiet_home")


def _columns(path: Path) -> dict[str, pa.Table]:
    """Every entity's rows on the ``t`` timeline as one table (static-only entities: empty)."""
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    temporal: dict[str, list[pa.RecordBatch]] = {}
    static: set[str] = set()
    for chunk in reader.stream().to_chunks():
        batch = chunk.to_record_batch()
        if "t" in batch.schema.names:
            temporal.setdefault(chunk.entity_path, []).append(batch)
        else:
            static.add(chunk.entity_path)
    tables = {k: pa.Table.from_batches(v) for k, v in temporal.items()}
    for entity in static - set(tables):
        tables[entity] = pa.table({})
    return tables


def _verify(path: Path) -> None:
    result = subprocess.run(
        [rerun_command(), "rrd", "verify", str(path)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr


def test_rollout_recording(tmp_path: Path) -> None:
    rollout_path, out = tmp_path / "r.npz", tmp_path / "r.rrd"
    assert (
        studio_main(
            ["rollout", "handmade", "--robot", "eels", "--steps", "60", "--out", str(rollout_path)]
        )
        == 0
    )
    assert studio_main(["view", str(rollout_path), "--out", str(out)]) == 0
    _verify(out)
    columns = _columns(out)
    for entity in (
        "/world/body",
        "/world/links",
        "/world/chassis",
        "/world/line",
        "/world/goal",
        "/world/com_path",
        "/joints/bend/measured",
        "/joints/twist/commanded",
        "/joints/twist/torque",
        "/events",
    ):
        assert entity in columns, entity
    rollout = load_rollout(rollout_path)
    measured = columns["/joints/twist/measured"]
    assert measured.num_rows == 60
    scalars = np.array(measured.column("Scalars:scalars").to_pylist())
    np.testing.assert_array_equal(scalars, rollout.position[:, 0::2])  # twists: even joints
    t = measured.column("t").to_numpy().astype("timedelta64[ns]").astype(np.int64) / 1e9
    np.testing.assert_allclose(t, rollout.time, atol=1e-9)
    body = columns["/world/body"]
    assert body.num_rows == 60  # 20 Hz rollout, under the 25 Hz body rate: every row
    events = [row[0] for row in columns["/events"].column("TextLog:text").to_pylist()]
    assert events == [f"episode ended: {rollout.meta['end']}"]


def _write_log(
    folder: Path,
    cycles: int,
    events_max_bytes: int = 10_000_000,
    more: Callable[[RunLog], None] | None = None,
) -> np.ndarray:
    """A small onboard log: ``cycles`` 100 Hz cycles of commands and replies from now on, and
    events written by ``onboard.logs.RunLog`` (the daemon's writer; rotated at
    ``events_max_bytes``)."""
    robot = load_robot("seels")
    ranges = MitRanges.for_robot(robot)
    n = robot.n_joints
    t0 = time.time()
    writer = RunLog(folder, channel="can0", max_bytes=events_max_bytes, backups=50)
    writer.event("lifecycle", text="ARMED: -> RAMP_IN")
    writer.event("guard", text="pitch_00 clamped")
    for second in range(20):  # per-second statistics: plotted, never logged as text
        writer.event("loop", cycles=100 * (second + 1), padding="x" * 40)
    writer.event("fault", reason="stale feedback from yaw_03")
    if more is not None:
        more(writer)
    writer.close()
    lines, commanded = [], np.zeros((cycles, n))
    for k in range(cycles):
        p = 0.3 * np.sin(0.05 * k + np.arange(n))
        commanded[k] = p
        frames = encode_commands(p, np.zeros(n), np.full(n, 1000.0), np.full(n, 50.0), 0.0, ranges)
        replies = encode_replies(
            np.array(robot.can_ids()), p * 0.9, np.zeros(n), np.full(n, 2.0), ranges
        )
        stamp = t0 + 0.01 * k
        for can_id, frame in zip(robot.can_ids(), np.asarray(frames), strict=True):
            lines.append(f"({stamp:.6f}) can0 {can_id:03X}#{bytes(frame).hex().upper()} T")
        for frame in np.asarray(replies):
            lines.append(f"({stamp + 0.001:.6f}) can0 000#{bytes(frame).hex().upper()} R")
    # a last line cut short (the daemon killed mid-write)
    lines.append(f"({t0 + 0.99:.6f}) can0 001#8000F")
    (folder / "can.log").write_text("\n".join(lines) + "\n")  # over the writer's empty one
    return commanded


def test_onboard_log_recording(tmp_path: Path) -> None:
    commanded = _write_log(tmp_path / "logs", cycles=50)
    out = tmp_path / "log.rrd"
    assert studio_main(["view", str(tmp_path / "logs"), "--robot", "seels", "--out", str(out)]) == 0
    _verify(out)
    columns = _columns(out)
    robot = load_robot("seels")
    ranges = MitRanges.for_robot(robot)
    got = np.array(columns["/joints/bend/commanded"].column("Scalars:scalars").to_pylist())
    assert got.shape == (50, robot.n_joints)  # SEELS: every joint bends
    step = (ranges.p[1][0] - ranges.p[0][0]) / 65535  # the 16-bit position field's resolution
    np.testing.assert_allclose(got, commanded, atol=step)
    torque = np.array(columns["/joints/bend/torque"].column("Scalars:scalars").to_pylist())
    current_step = (ranges.i[1][0] - ranges.i[0][0]) / 4095
    constant = robot.actuator_of(0).torque_constant
    np.testing.assert_allclose(torque, 2.0 * constant, atol=current_step * constant)
    cycles = columns["/joints/bend/measured"].column("cycle").to_pylist()
    assert cycles == list(range(50))
    texts = [row[0] for row in columns["/events"].column("TextLog:text").to_pylist()]
    levels = [row[0] for row in columns["/events"].column("TextLog:level").to_pylist()]
    assert texts == [
        "lifecycle: ARMED: -> RAMP_IN",
        "guard: pitch_00 clamped",
        "fault: stale feedback from yaw_03",
    ]
    assert levels == ["INFO", "WARN", "ERROR"]
    assert "/world/body" in columns and "/joints/twist/measured" not in columns
    # The body at 25 Hz (every 4th of the 100 Hz cycles), its virtual chassis with it.
    assert columns["/world/body"].num_rows == columns["/world/chassis"].num_rows == 13
    assert len(columns["/world/chassis"].column("Arrows3D:vectors")[0]) == 3


def test_every_segment_of_a_rotated_events_log_is_shown(tmp_path: Path) -> None:
    _write_log(tmp_path / "logs", cycles=10, events_max_bytes=300)
    assert len(event_segments(tmp_path / "logs")) > 3  # the events rotated
    out = tmp_path / "log.rrd"
    assert studio_main(["view", str(tmp_path / "logs"), "--robot", "seels", "--out", str(out)]) == 0
    texts = [row[0] for row in _columns(out)["/events"].column("TextLog:text").to_pylist()]
    assert texts == [  # the first two from the oldest segment, the fault from the newest
        "lifecycle: ARMED: -> RAMP_IN",
        "guard: pitch_00 clamped",
        "fault: stale feedback from yaw_03",
    ]


def test_a_log_without_a_robot_is_refused(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    _write_log(tmp_path / "logs", cycles=3)
    assert studio_main(["view", str(tmp_path / "logs"), "--out", str(tmp_path / "x.rrd")]) == 2
    assert "--robot" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_a_cycle_without_a_frame_holds_the_last_value() -> None:
    v = np.array([[np.nan, 1.0, np.nan], [2.0, np.nan, np.nan], [np.nan, 3.0, np.nan]])
    held = _hold_last(v)
    np.testing.assert_array_equal(held[:, :2], [[2.0, 1.0], [2.0, 1.0], [2.0, 3.0]])
    assert np.isnan(held[:, 2]).all()  # never heard: stays unknown


def test_the_line_is_drawn_where_the_episode_drew_it(tmp_path: Path) -> None:
    """A random start yaw turns the line with the robot: the view takes the rollout's own line
    (and goal), not the task's defaults."""
    config = LineFollowConfig(
        max_steps=10, randomisation=RandomisationConfig(start_yaw=True), goal_distance=7.0
    )
    env = LineFollowEnv("seels", config)
    rollout = record_rollout(env, handmade_policy(env), seed=3)
    path = tmp_path / "r.npz"
    save_rollout(rollout, path)
    run = load_run(path)
    np.testing.assert_allclose(run.line_direction, env.line_direction)
    np.testing.assert_allclose(run.line_start[:2], env.line_start[:2])
    assert run.goal_distance == 7.0
    default = LineFollowConfig().line_yaw_offset
    assert not np.allclose(run.line_direction, [np.cos(default), np.sin(default)])


def test_steering_state_is_plotted_from_the_onboard_steer_events(tmp_path: Path) -> None:
    # The events as onboard.logs.RunLog writes them (the writer the daemon uses), beside a log.
    states = [(0.1 * k, 0.01 * k, -0.02 * k, 1.5) for k in range(5)]

    def steer(writer: RunLog) -> None:
        for t, u, error, reference in states:
            writer.event("steer", t=t, u=u, heading_error=error, reference=reference, let_go=False)

    _write_log(tmp_path / "logs", cycles=20, more=steer)
    out = tmp_path / "steer.rrd"
    assert studio_main(["view", str(tmp_path / "logs"), "--robot", "seels", "--out", str(out)]) == 0
    columns = _columns(out)
    u = [row[0] for row in columns["/steering/u"].column("Scalars:scalars").to_pylist()]
    error = [row[0] for row in columns["/steering/heading"].column("Scalars:scalars").to_pylist()]
    assert u == pytest.approx([s[1] for s in states])
    assert error == pytest.approx([np.degrees(s[2]) for s in states])
    texts = [row[0] for row in columns["/events"].column("TextLog:text").to_pylist()]
    assert not any(text.startswith("steer:") for text in texts)  # plotted, not logged as text
