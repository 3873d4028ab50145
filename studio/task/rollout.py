"""Deterministic rollouts: what a policy did, recorded for the sidewinding metrics and the fitter.

A rollout file is a NumPy ``.npz`` (no pickles).  Arrays are ``(time, ...)`` at the policy rate
(one row per env step, sampled after the step) unless named otherwise; SI units, radians:

==================  ===================  ==================================================
field               shape                meaning
==================  ===================  ==================================================
time                (T,)                 s since reset
action              (T, J)               policy output in [-1, 1]
commanded           (T, J)               desired set-points (action × joint action range; in
                                         residual mode the hand-made gait plus the residual)
setpoint            (T·C, J)             set-points after the onboard guards, every command
setpoint_time       (T·C,)               cycle (C per step, at ``command_rate_hz``)
position            (T, J)               measured joint angles
velocity            (T, J)               measured joint rates, rad/s
torque              (T, J)               actuator torques, N·m
chassis_origin      (T, 3)               virtual chassis origin (centre of mass of the links), m
chassis_axes        (T, 3, 3)            chassis axes as rows (0 long, 1 width, 2 normal)
centre_of_mass      (T, 3)               whole-robot centre of mass, m
base_pose           (T, 7)               head link pose: position m, quaternion w x y z
                                         (NaN in files written before it was recorded)
link_heights        (T, L)               link centre heights above the ground, m
link_contacts       (T, L)               link touches the ground (bool)
p, d, psi           (T,)                 line task: remaining distance (m), distance from the
                                         line (m), heading error (rad)
distance            (T,)                 distance covered along the line, m
reward              (T,)                 total reward
reward_terms        (T, R)               each term, named by ``reward_term_names`` (R,)
joint_names         (J,)                 robot order
meta                ()                   JSON text: robot, description_hash, policy_hash,
                                         seed, rates, episode_duration, end reason, version
==================  ===================  ==================================================
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from shared import __version__
from shared.robot import description_hash
from studio.errors import StudioError
from studio.sim.replay import DEFAULT_DURATION
from studio.task.line_follow import LineFollowEnv
from studio.task.metrics import SidewindingReport, sidewinding_report

FloatArray = npt.NDArray[np.float64]
Policy = Callable[[npt.NDArray[np.float32]], npt.ArrayLike]


@dataclass(frozen=True)
class Rollout:
    time: FloatArray
    action: FloatArray
    commanded: FloatArray
    setpoint: FloatArray
    setpoint_time: FloatArray
    position: FloatArray
    velocity: FloatArray
    torque: FloatArray
    chassis_origin: FloatArray
    chassis_axes: FloatArray
    centre_of_mass: FloatArray
    base_pose: FloatArray
    link_heights: FloatArray
    link_contacts: npt.NDArray[np.bool_]
    p: FloatArray
    d: FloatArray
    psi: FloatArray
    distance: FloatArray
    reward: FloatArray
    reward_terms: FloatArray
    reward_term_names: npt.NDArray[np.str_]
    joint_names: npt.NDArray[np.str_]
    meta: dict[str, Any]

    @property
    def steps(self) -> int:
        return int(self.time.shape[0])

    @property
    def episode_duration(self) -> float:
        """s of the episode it recorded (its meta's; ``DEFAULT_DURATION`` for a file without)."""
        return float(self.meta.get("episode_duration", DEFAULT_DURATION))


def record_rollout(
    env: LineFollowEnv,
    policy: Policy,
    *,
    seed: int = 0,
    steps: int | None = None,
    policy_hash: str | None = None,
) -> Rollout:
    """Run ``policy`` from ``env.reset(seed=seed)`` until the episode ends (or ``steps``)."""
    steps = steps or env.config.max_steps
    obs, _ = env.reset(seed=seed)
    physics = env.physics
    trace: list[FloatArray] = []
    physics.setpoint_trace = trace
    rows: dict[str, list[Any]] = {name: [] for name in _STEP_FIELDS}
    end = "steps"
    term_names: list[str] | None = None
    try:
        for _ in range(steps):
            action = np.asarray(policy(obs), dtype=np.float64)
            obs, reward, terminated, truncated, info = env.step(action)
            frame = env._frame
            terms = info["reward_terms"]
            term_names = term_names or list(terms)
            links = physics.link_positions()
            values = {
                "time": physics.time,
                "action": np.clip(action, -1.0, 1.0),
                "commanded": env.last_desired,
                "position": physics.joint_positions(),
                "velocity": physics.joint_velocities(),
                "torque": physics.joint_torques(),
                "chassis_origin": frame.origin if frame is not None else np.full(3, np.nan),
                "chassis_axes": frame.axes if frame is not None else np.full((3, 3), np.nan),
                "centre_of_mass": physics.centre_of_mass(),
                "base_pose": physics.base_pose(),
                "link_heights": links[:, 2],
                "link_contacts": physics.links_in_contact(),
                "p": info["p"],
                "d": info["d"],
                "psi": info["psi"],
                "distance": info["distance"],
                "reward": reward,
                "reward_terms": [terms[name] for name in term_names],
            }
            for name, value in values.items():
                rows[name].append(value)
            if terminated or truncated:
                end = _end_reason(info)
                break
    finally:
        physics.setpoint_trace = None
    c = env.config
    meta = {
        "robot": env.robot.name,
        "description_hash": description_hash(env.robot),
        "policy_hash": policy_hash,
        "seed": seed,
        "policy_rate_hz": c.policy_rate_hz,
        "command_rate_hz": env.physics.command_rate_hz,
        "episode_duration": c.max_steps * c.policy_dt,
        "end": end,
        "code_version": __version__,
        # The task's geometry as this episode drew it (a random start yaw turns the line).
        "line_start": [float(v) for v in env.line_start],
        "line_direction": [float(v) for v in env.line_direction],
        "goal_distance": c.goal_distance,
        "corridor": c.corridor,
    }
    command_dt = physics.command_dt
    return Rollout(
        **{name: np.array(rows[name]) for name in _STEP_FIELDS},
        setpoint=np.array(trace),
        setpoint_time=command_dt * np.arange(1, len(trace) + 1, dtype=np.float64),
        reward_term_names=np.array(term_names or []),
        joint_names=np.array(env.robot.joint_names),
        meta=meta,
    )


def _end_reason(info: dict[str, Any]) -> str:
    if info["diverged"]:
        return f"diverged: {info['diverged']}"
    if info["reached_goal"]:
        return "reached goal"
    if info.get("tracking_fault"):
        return "tracking fault"
    return "left corridor" if info["left_corridor"] else "truncated"


_STEP_FIELDS = (
    "time",
    "action",
    "commanded",
    "position",
    "velocity",
    "torque",
    "chassis_origin",
    "chassis_axes",
    "centre_of_mass",
    "base_pose",
    "link_heights",
    "link_contacts",
    "p",
    "d",
    "psi",
    "distance",
    "reward",
    "reward_terms",
)


_ADDED_LATER = {"base_pose": 7}  # fields older rollout files lack: read as NaN, (T, width)


def save_rollout(rollout: Rollout, path: str | Path) -> str:
    """Write ``path`` (.npz, no pickles); returns its ``sha256:`` content hash."""
    path = Path(path)
    arrays = {f.name: getattr(rollout, f.name) for f in fields(rollout) if f.name != "meta"}
    with path.open("wb") as handle:
        np.savez_compressed(handle, meta=np.array(json.dumps(rollout.meta)), **arrays)
    return file_hash(path)


def load_rollout(path: str | Path) -> Rollout:
    """Read a rollout file; raises StudioError for a file that is not one (naming a missing
    field), OSError for one that cannot be read."""
    try:
        archive = np.load(Path(path), allow_pickle=False)
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise StudioError(f"{path}: not a rollout file (.npz): {exc}") from exc
    with archive as data:
        names = [f.name for f in fields(Rollout)]
        missing = [n for n in names if n not in data.files and n not in _ADDED_LATER]
        if missing:
            raise StudioError(f"{path}: not a rollout file, missing {', '.join(missing)}")
        values = {n: data[n] for n in names if n != "meta" and n in data.files}
        for name, width in _ADDED_LATER.items():
            if name not in values:
                values[name] = np.full((values["time"].size, width), np.nan)
        meta = json.loads(str(data["meta"]))
    return Rollout(**values, meta=meta)


def file_hash(path: str | Path) -> str:
    return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rollout_report(rollout: Rollout, twist_joints: list[int]) -> SidewindingReport:
    """The sidewinding metrics of a recorded rollout."""
    return sidewinding_report(
        centre_of_mass=rollout.centre_of_mass,
        chassis_axes=rollout.chassis_axes,
        link_heights=rollout.link_heights,
        link_contacts=rollout.link_contacts,
        joint_positions=rollout.position,
        twist_joints=twist_joints,
        distance_along_line=rollout.distance,
        lateral_distance=rollout.d,
        episode_duration=float(rollout.meta["episode_duration"]),
    )
