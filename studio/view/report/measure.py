"""Measuring the report: every gait's row (certified and replayed over the RL span) and the jobs
that make them (top-level functions: they run in worker processes, which
``studio.view.report.runner`` spreads them over)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from shared.gaiteval import coefficients, positions
from shared.gaitfile import GaitFile, load_gait
from shared.robot import RobotDescription, load_robot
from studio.artefacts import ZOO
from studio.gaits.acf import acf_gait, annealed_chain_fitting
from studio.gaits.certify import certify, periodic_span
from studio.gaits.periodic import Form
from studio.gaits.pipeline import distil
from studio.gaits.robustness import VariantResult, replay_variant
from studio.learn.policy import policy_in_env
from studio.sim.physics import ModelVariant
from studio.sim.replay import Replay, line_coordinates, replay_gait
from studio.task.metrics import jump_events, windup_events
from studio.task.rollout import Rollout, record_rollout
from studio.view.report.settings import RobotCase

FloatArray = npt.NDArray[np.float64]


# --- rows ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    """One gait (or the policy) measured over the robot's span (see the module text)."""

    label: str
    certified: bool | None  # None: not a gait (the policy)
    why: str  # the first refusal reason, "" when certified
    distance: float  # m along the line at the end of the span
    speed: float  # m/s over the span
    lateral_max: float  # m
    lateral_final: float  # m, |offset| at the end of the span
    windup: int  # twist joints reaching their hard stops (commanded trajectory)
    jumps: int  # commanded changes beyond the rate limit over their interval
    peak_torque: float  # N·m
    max_twist: float  # rad, largest |twist| measured
    time: FloatArray = field(repr=False)  # (time,) s: the commanded trajectory's samples
    commanded: FloatArray = field(repr=False)  # (time, joint) rad
    path: FloatArray = field(repr=False)  # (sample, 2) m: along, across
    gait: GaitFile | None = field(default=None, repr=False)


def _detect(t: FloatArray, q: FloatArray, robot: RobotDescription) -> tuple[int, int]:
    return windup_events(t, q, robot).count, jump_events(t, q, robot).count


def policy_row(rollout: Rollout, robot: RobotDescription) -> Row:
    span = float(rollout.time[-1])
    along = rollout.distance
    start = np.asarray(rollout.meta["line_start"])
    direction = np.asarray(rollout.meta["line_direction"])
    relative = rollout.chassis_origin[:, :2] - start
    across = relative[:, 1] * direction[0] - relative[:, 0] * direction[1]
    windup, jumps = _detect(rollout.time, rollout.commanded, robot)
    twist = robot.twist_mask()
    return Row(
        label=f"RL policy (zoo/{rollout.meta.get('zoo', '?')})",
        certified=None,
        why="",
        distance=float(along[-1]),
        speed=float(along[-1]) / span,
        lateral_max=float(np.abs(rollout.d).max()),
        lateral_final=float(np.abs(rollout.d[-1])),
        windup=windup,
        jumps=jumps,
        peak_torque=float(np.abs(rollout.torque).max()),
        max_twist=float(np.abs(rollout.position[:, twist]).max()) if twist.any() else 0.0,
        time=rollout.time,
        commanded=rollout.commanded,
        path=np.column_stack([along, across]),
    )


def _gait_row(
    label: str,
    gait: GaitFile,
    robot: RobotDescription,
    span: float,
    events: tuple[int, int] | None = None,
) -> Row:
    """Certify ``gait`` (its replay: ``span`` s of gait) and measure the first ``span`` s."""
    result = certify(gait, robot, periodic_span(gait, span))
    replay: Replay | None = result.replay
    if replay is None:  # refused on its bounds before any replay: replay it anyway
        replay = replay_gait(gait, robot, duration=span)
    within = replay.time <= span + 1e-9
    along, across = line_coordinates(replay.chassis_origin[within])
    t = replay.time[within]
    commanded = np.atleast_2d(positions(coefficients(gait), t))
    if events is None:
        events = _detect(t[1:], commanded[1:], robot)
    twist = robot.twist_mask()
    position = replay.position[within]
    return Row(
        label=label,
        certified=result.passed,
        why="" if result.passed else (result.reasons or ["replay did not run"])[0],
        distance=float(along[-1]),
        speed=float(along[-1]) / max(float(t[-1]), 1e-9),
        lateral_max=float(np.abs(across).max()),
        lateral_final=float(abs(across[-1])),
        windup=events[0],
        jumps=events[1],
        peak_torque=float(np.abs(replay.torque[within]).max()),
        max_twist=float(np.abs(position[:, twist]).max()) if twist.any() else 0.0,
        time=t,
        commanded=commanded,
        path=np.column_stack([along, across]),
        gait=result.gait,
    )


# --- jobs (top-level functions: they run in worker processes) ---------------------------------


def job_rollout(robot_name: str, zoo: str, steps: int) -> Rollout:
    env, act, digest = policy_in_env(robot_name, ZOO / zoo / "policy.zip")
    rollout = record_rollout(env, act, seed=0, steps=steps, policy_hash=digest)
    rollout.meta["zoo"] = zoo
    return rollout


def job_distil(
    rollout: Rollout, robot_name: str, label: str, form: Form, k: int, harmonic: bool
) -> Row:
    robot = load_robot(robot_name)
    span = float(rollout.time[-1])
    distilled = distil(rollout, robot, form=form, k=k, harmonic=harmonic, duration=span)
    return _gait_row(label, distilled.gait, robot, span)


def job_gait(path: Path, robot_name: str, label: str, span: float) -> Row:
    return _gait_row(label, load_gait(path), load_robot(robot_name), span)


@dataclass(frozen=True)
class AcfOutcome:
    row: Row
    keyframe_t: FloatArray
    keyframe_q: FloatArray
    t: FloatArray
    q: FloatArray
    windup: tuple[tuple[int, float], ...]  # (joint, time s)
    jumps: tuple[tuple[int, float], ...]
    residual: float  # m, mean RMS distance of the chain to the backbone over the keyframes
    cycles: int  # keyframe cycles fitted, each warm-started from the last


def job_acf(robot_name: str, keyframes: int, cycles: int, span: float) -> AcfOutcome:
    robot = load_robot(robot_name)
    result = annealed_chain_fitting(robot, keyframes, keyframe_cycles=cycles)
    gait = acf_gait(robot, result)
    label = f"ACF ({keyframes} keyframes" + (
        f", fitted over {cycles} cycles)" if cycles > 1 else ")"
    )
    row = _gait_row(label, gait, robot, span, (result.windup.count, result.jumps.count))
    return AcfOutcome(
        row,
        result.keyframe_t,
        result.keyframe_q,
        result.t,
        result.q,
        tuple((e.joint, e.time) for e in result.windup.events),
        tuple((e.joint, e.time) for e in result.jumps.events),
        float(np.mean(result.residuals)),
        cycles,
    )


def job_variant(
    gait: GaitFile, robot_name: str, variant: ModelVariant, span: float
) -> VariantResult:
    return replay_variant(gait, load_robot(robot_name), variant, duration=span, until=span)


@dataclass
class RobotResults:
    case: RobotCase
    rollout: Rollout
    rows: list[Row]
    harmonic: dict[int, Row]
    independent: dict[int, Row]
    acfs: list[AcfOutcome]
    robustness: dict[str, list[VariantResult]]  # row label -> one result per variant
