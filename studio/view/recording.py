"""``snakegait-studio view RUN --out RUN.rrd [--spawn]``: a run in the rerun viewer.

RUN is one of

* a studio rollout (``.npz``, ``studio.task.rollout``): joints, base pose, virtual chassis, centre
  of mass, the line task;
* an onboard log directory (``can.log`` in candump format + ``events.jsonl``): commanded angles
  from the MIT commands, measured angles and torques from the replies, lifecycle / clamp / fault
  events (``--robot`` names the robot);
* a demo folder (``snakegait-studio demo``): its onboard logs, placed in the world by
  firmware_sim's ground truth (``telemetry.jsonl``), aligned to the bus by the measured angles.

Entities: ``world/body`` (line strip through the joints, forward kinematics of the measured angles,
``shared.kinematics``), ``world/links`` (link centres), ``world/chassis`` (axes as arrows),
``world/line`` and ``world/goal``, ``world/com_path``; ``joints/<bend|twist>/commanded``,
``.../measured`` and ``.../torque`` (one ``Scalars`` entity of all joints of a kind, sent with
``send_columns``); ``steering/u``, ``steering/heading``, ``steering/reference`` (degrees; from
the onboard ``steer`` events, when the run steered); ``events`` (``TextLog``).  Timelines ``t``
(duration, s) and ``cycle``.  The blueprint puts the 3-D view left, bend, twist and steering
plots right, events below.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from firmware_sim.plants.mujoco_plant import read_telemetry
from onboard.logs import read_can_log, read_events
from shared.chassis import virtual_chassis
from shared.gaitfile import load_gait
from shared.kinematics import chain_points, link_centres
from shared.mit import MitRanges, decode_commands, decode_replies
from shared.robot import RobotDescription, load_robot
from studio.errors import StudioError
from studio.extras import require
from studio.task.config import LineFollowConfig
from studio.task.rollout import load_rollout

# This module is all about rerun (the rule is in studio.extras).
if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb
else:
    rr = require("rerun")
    rrb = require("rerun.blueprint")

FloatArray = npt.NDArray[np.float64]
BODY_RATE_HZ = 25.0  # 3-D body samples per second (the plots keep every cycle)
APPLICATION_ID = "snakegait"


@dataclass
class RunData:
    """A run in one shape, rows at the run's own cycle rate."""

    robot: RobotDescription
    t: FloatArray  # (T,) s
    cycle: npt.NDArray[np.int64]  # (T,)
    measured: FloatArray  # (T, J) rad
    commanded: FloatArray | None = None  # (T, J) rad
    torque: FloatArray | None = None  # (T, J) N·m
    base_pose: FloatArray | None = None  # (T, 7)
    chassis_origin: FloatArray | None = None  # (T, 3)
    chassis_axes: FloatArray | None = None  # (T, 3, 3)
    com: FloatArray | None = None  # (T, 3)
    line_start: FloatArray | None = None  # (3,)
    line_direction: FloatArray | None = None  # (2,)
    goal_distance: float | None = None
    events: list[tuple[float, str, str]] = field(default_factory=list)  # (t, level, text)
    source: str = ""
    # The steering state at each controller update (onboard ``steer`` events): (t s, u,
    # heading error rad, reference rad), or None for a run that did not steer.
    steering: FloatArray | None = None


# --- loading ----------------------------------------------------------------------------------


def load_run(run: Path, robot: str | None = None) -> RunData:
    """Read a rollout file, an onboard log directory or a demo folder (see the module text)."""
    if run.is_file():
        return _from_rollout(run)
    if (run / "onboard" / "can.log").exists():
        return _from_demo(run)
    if (run / "can.log").exists():
        if robot is None:
            raise StudioError(f"{run}: an onboard log does not name its robot; pass --robot")
        return _from_onboard_log(run, load_robot(robot))
    raise FileNotFoundError(f"{run}: not a rollout file, an onboard log dir or a demo folder")


def _from_rollout(path: Path) -> RunData:
    rollout = load_rollout(path)
    robot = load_robot(str(rollout.meta["robot"]))
    config = LineFollowConfig()
    heading = config.line_yaw_offset
    # The line as the episode drew it; rollouts written before it was recorded: the defaults.
    meta = rollout.meta
    direction = np.asarray(
        meta.get("line_direction", [math.cos(heading), math.sin(heading)]), dtype=np.float64
    )
    start = np.asarray(meta.get("line_start", rollout.chassis_origin[0][:2]), dtype=np.float64)
    goal = float(meta.get("goal_distance", config.goal_distance))
    end = str(rollout.meta.get("end", ""))
    return RunData(
        robot=robot,
        t=rollout.time,
        cycle=np.arange(1, rollout.time.size + 1),
        measured=rollout.position,
        commanded=rollout.commanded,
        torque=rollout.torque,
        base_pose=rollout.base_pose,
        chassis_origin=rollout.chassis_origin,
        chassis_axes=rollout.chassis_axes,
        com=rollout.centre_of_mass,
        line_start=start,
        line_direction=direction,
        goal_distance=goal,
        events=[(float(rollout.time[-1]), "INFO", f"episode ended: {end}")] if end else [],
        source=f"rollout {path.name}",
    )


def can_frames(logs: Path) -> tuple[FloatArray, npt.NDArray[np.int64], list[bytes]]:
    """(timestamps s, CAN IDs, payloads) of every segment of the onboard CAN log in ``logs``,
    oldest first (:func:`onboard.logs.read_can_log`, python-can's candump reader)."""
    stamps, ids, payloads = [], [], []
    for message in read_can_log(logs):
        stamps.append(message.timestamp)
        ids.append(message.arbitration_id)
        payloads.append(bytes(message.data))
    return np.array(stamps), np.array(ids, dtype=np.int64), payloads


def _from_onboard_log(logs: Path, robot: RobotDescription) -> RunData:
    stamps, ids, payloads = can_frames(logs)
    if stamps.size == 0:
        raise StudioError(f"{logs / 'can.log'}: no frames")
    ranges = MitRanges.for_robot(robot)
    joint_of = {can_id: j for j, can_id in enumerate(robot.can_ids())}
    n = robot.n_joints
    lengths = np.array([len(p) for p in payloads])
    is_command = np.isin(ids, list(joint_of)) & (lengths == 8)
    specials = np.array([p[:7] == b"\xff" * 7 for p in payloads])
    is_command &= ~specials
    is_reply = (ids == robot.host_can_id) & (lengths == 6)
    # A cycle starts with the command to the first joint.
    first = robot.can_ids()[0]
    starts = np.flatnonzero(is_command & (ids == first))
    if starts.size == 0:
        raise StudioError(f"{logs / 'can.log'}: no set-point commands")
    cycle_of = np.searchsorted(starts, np.arange(ids.size), side="right") - 1  # -1: before
    rows = starts.size
    commanded = np.full((rows, n), np.nan)
    command_index = np.flatnonzero(is_command & (cycle_of >= 0))
    joints = np.array([joint_of[int(ids[i])] for i in command_index])
    decoded = decode_commands(
        np.frombuffer(b"".join(payloads[i] for i in command_index), np.uint8).reshape(-1, 8),
        _ranges_for(ranges, list(joints)),
    )
    commanded[cycle_of[command_index], joints] = decoded.p
    measured = np.full((rows, n), np.nan)
    torque = np.full((rows, n), np.nan)
    reply_index = np.flatnonzero(is_reply & (cycle_of >= 0))
    reply_joint = np.array([joint_of.get(payloads[i][0], -1) for i in reply_index])
    keep = reply_joint >= 0
    reply_index, reply_joint = reply_index[keep], reply_joint[keep]
    if reply_index.size:
        replies = decode_replies(
            np.frombuffer(b"".join(payloads[i] for i in reply_index), np.uint8).reshape(-1, 6),
            _ranges_for(ranges, list(reply_joint)),
        )
        per_joint = np.array([robot.actuator_of(j).torque_constant for j in range(n)])
        constants = per_joint[reply_joint]
        measured[cycle_of[reply_index], reply_joint] = replies.p
        torque[cycle_of[reply_index], reply_joint] = replies.i * constants
    measured, torque = _hold_last(measured), _hold_last(torque)
    origin = float(stamps[0])
    logged = read_events(logs)
    return RunData(
        robot=robot,
        t=stamps[starts] - origin,
        cycle=np.arange(rows),
        measured=np.nan_to_num(measured),
        commanded=_hold_last(commanded),
        torque=np.nan_to_num(torque),
        events=_events(logged, origin),
        steering=_steering(logged, origin),
        source=f"onboard log {logs}",
    )


def _ranges_for(ranges: MitRanges, joints: list[int]) -> MitRanges:
    """The per-joint ranges reordered for frames of the given joints."""
    index = np.asarray(joints, dtype=np.int64)
    picked = {}
    for f in fields(ranges):
        low, high = getattr(ranges, f.name)
        picked[f.name] = (np.asarray(low)[index], np.asarray(high)[index])
    return MitRanges(**picked)


def _hold_last(values: FloatArray) -> FloatArray:
    """NaN entries (a cycle without that joint's frame) take the joint's last known value;
    those before its first frame take the first one.  A joint never heard stays NaN."""
    known = ~np.isnan(values)
    rows = np.arange(values.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(known, rows, 0), axis=0)
    held = np.take_along_axis(values, last, axis=0)
    first = known.argmax(axis=0)
    return np.where(rows < first, values[first, np.arange(values.shape[1])], held)


def _events(logged: list[dict[str, Any]], origin: float) -> list[tuple[float, str, str]]:
    out = []
    for event in logged:
        kind = event.get("kind", "")
        if kind in ("loop", "steer"):
            continue  # per-second statistics and the steering state are plotted, not logged
        level = {"fault": "ERROR", "guard": "WARN"}.get(kind, "INFO")
        text = event.get("text") or event.get("reason") or json.dumps(event)
        out.append((float(event.get("time", origin)) - origin, level, f"{kind}: {text}"))
    return out


def _steering(logged: list[dict[str, Any]], origin: float) -> FloatArray | None:
    """(t, u, heading error, reference) rows of the onboard ``steer`` events (time from the
    wall clock, as the other events), or None when there are none."""
    rows = []
    for event in logged:
        if event.get("kind") != "steer":
            continue
        error = event.get("heading_error")
        rows.append(
            (
                float(event["time"]) - origin,
                float(event["u"]),
                math.nan if error is None else float(error),
                float(event["reference"]),
            )
        )
    return np.array(rows) if rows else None


def _from_demo(folder: Path) -> RunData:
    robot = load_robot(load_gait(folder / "gait.json").robot.name)
    run = _from_onboard_log(folder / "onboard", robot)
    telemetry = folder / "telemetry.jsonl"
    if telemetry.exists():
        rows = read_telemetry(telemetry)
        t = np.array([r["t"] for r in rows])
        joints = np.array([r["joint_positions"] for r in rows])
        pose = np.array([r["base_position"] + r["base_quaternion"] for r in rows])
        com = np.array([r["centre_of_mass"] for r in rows])
        shift = align_clocks(run.t, run.measured, t, joints)
        run.base_pose = np.stack([np.interp(run.t + shift, t, pose[:, k]) for k in range(7)], 1)
        run.base_pose[:, 3:] /= np.linalg.norm(run.base_pose[:, 3:], axis=1, keepdims=True)
        run.com = np.stack([np.interp(run.t + shift, t, com[:, k]) for k in range(3)], 1)
        links = np.array([r["links"][0] for r in rows])
        run.line_start = np.array([np.interp(shift, t, links[:, k]) for k in range(3)])
        heading = LineFollowConfig.line_yaw_offset
        run.line_direction = np.array([math.cos(heading), math.sin(heading)])
        run.source = f"demo {folder} (base pose from firmware_sim, clock offset {shift:.3f} s)"
    return run


def align_clocks(
    t_bus: FloatArray, q_bus: FloatArray, t_truth: FloatArray, q_truth: FloatArray
) -> float:
    """Offset (s) to add to bus time to get ground-truth time: the shift that best matches the
    measured angles on the bus with the simulator's own (searched on a 10 ms grid)."""
    span = float(t_truth[-1] - t_truth[0])
    candidates = np.arange(0.0, max(span - float(t_bus[-1] - t_bus[0]), 0.0) + 1e-9, 0.01)
    if candidates.size <= 1:
        return 0.0
    sample = np.linspace(0, t_bus.size - 1, min(400, t_bus.size)).astype(int)
    best, best_error = 0.0, math.inf
    for shift in candidates:
        truth = np.stack(
            [
                np.interp(t_bus[sample] + shift, t_truth, q_truth[:, j])
                for j in range(q_truth.shape[1])
            ],
            1,
        )
        error = float(np.mean(np.abs(truth - q_bus[sample])))
        if error < best_error:
            best, best_error = float(shift), error
    return best


# --- logging ----------------------------------------------------------------------------------


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="world", name="robot"),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="joints/bend", name="bend joints"),
                    rrb.TimeSeriesView(origin="joints/twist", name="twist joints"),
                    rrb.TimeSeriesView(origin="steering", name="steering"),
                ),
                column_shares=[3, 2],
            ),
            rrb.TextLogView(origin="events", name="events"),
            row_shares=[4, 1],
        ),
        collapse_panels=True,
    )


def write_recording(run: RunData, out: Path) -> None:
    """Log ``run`` into the rerun file ``out``."""
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(out)
    rec.send_blueprint(blueprint())
    times = [rr.TimeColumn("t", duration=run.t), rr.TimeColumn("cycle", sequence=run.cycle)]
    robot = run.robot
    kinds = np.array([j.kind for j in robot.joints])
    for kind in ("bend", "twist"):
        index = np.flatnonzero(kinds == kind)
        if index.size == 0:
            continue
        names = [robot.joints[i].name for i in index]
        series = {"measured": run.measured, "commanded": run.commanded, "torque": run.torque}
        for what, values in series.items():
            if values is None:
                continue
            entity = f"joints/{kind}/{what}"
            rec.log(entity, rr.SeriesLines(names=[f"{n} {what}" for n in names]), static=True)
            rec.send_columns(
                entity, indexes=times, columns=rr.Scalars.columns(scalars=values[:, index])
            )
    _log_world(rec, run)
    if run.steering is not None:
        steer_t = [rr.TimeColumn("t", duration=np.maximum(run.steering[:, 0], 0.0))]
        for column, name in ((1, "u"), (2, "heading error °"), (3, "reference °")):
            values = run.steering[:, column]
            values = values if column == 1 else np.degrees(values)
            entity = f"steering/{name.split()[0]}"
            rec.log(entity, rr.SeriesLines(names=[name]), static=True)
            rec.send_columns(entity, indexes=steer_t, columns=rr.Scalars.columns(scalars=values))
    for t, level, text in run.events:
        rec.set_time("t", duration=max(t, 0.0))
        rec.log("events", rr.TextLog(text, level=level))
    rec.flush()
    rec.disconnect()


def _log_world(rec: rr.RecordingStream, run: RunData) -> None:
    step = max(
        1, round(1.0 / (BODY_RATE_HZ * float(np.median(np.diff(run.t))))) if run.t.size > 1 else 1
    )
    rows = np.arange(0, run.t.size, step)
    times = [
        rr.TimeColumn("t", duration=run.t[rows]),
        rr.TimeColumn("cycle", sequence=run.cycle[rows]),
    ]
    pose = run.base_pose[rows] if run.base_pose is not None else None
    points = chain_points(run.robot, run.measured[rows], pose)
    rec.send_columns(
        "world/body",
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=list(points)).partition([1] * rows.size),
    )
    centres = link_centres(points)
    links = run.robot.links.count
    rec.log("world/links", rr.Points3D.from_fields(radii=run.robot.links.radius), static=True)
    rec.send_columns(
        "world/links",
        indexes=times,
        columns=rr.Points3D.columns(positions=centres.reshape(-1, 3)).partition(
            [links] * rows.size
        ),
    )
    if run.chassis_origin is not None and run.chassis_axes is not None:
        origin, axes = run.chassis_origin[rows], run.chassis_axes[rows]
    else:  # the virtual chassis of the forward-kinematics body, as the studio computes it
        origin, axes = _chassis(centres, np.full(links, run.robot.links.mass))
    good = np.all(np.isfinite(origin), axis=1) & np.all(np.isfinite(axes), axis=(1, 2))
    rec.log(
        "world/chassis",
        rr.Arrows3D.from_fields(colors=[[230, 60, 60], [60, 200, 60], [60, 90, 230]]),
        static=True,
    )
    rec.send_columns(
        "world/chassis",
        indexes=[
            rr.TimeColumn("t", duration=run.t[rows][good]),
            rr.TimeColumn("cycle", sequence=run.cycle[rows][good]),
        ],
        columns=rr.Arrows3D.columns(
            origins=np.repeat(origin[good], 3, axis=0), vectors=0.5 * axes[good].reshape(-1, 3)
        ).partition([3] * int(good.sum())),
    )
    if run.com is not None:
        path = run.com[np.all(np.isfinite(run.com), axis=1)]
        rec.log("world/com_path", rr.LineStrips3D([path]), static=True)
    if run.line_start is not None and run.line_direction is not None:
        length = run.goal_distance or 20.0
        start = np.array([run.line_start[0], run.line_start[1], 0.0])
        end = start + length * np.array([*run.line_direction, 0.0])
        rec.log("world/line", rr.LineStrips3D([[start, end]], colors=[[240, 180, 40]]), static=True)
        if run.goal_distance is not None:
            rec.log(
                "world/goal", rr.Points3D([end], radii=0.15, colors=[[240, 180, 40]]), static=True
            )


def rerun_command() -> str:
    """The ``rerun`` executable installed beside this interpreter (a venv need not be active)."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else "rerun"


def _chassis(centres: FloatArray, masses: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Virtual chassis origins (T, 3) and axes (T, 3, 3) of link centres (T, links, 3)."""
    frames, previous = [], None
    for links in centres:
        previous = virtual_chassis(links, masses, previous)
        frames.append(previous)
    return np.array([f.origin for f in frames]), np.array([f.axes for f in frames])
