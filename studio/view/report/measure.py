"""Measuring the report: every gait's row (certified and replayed over the RL span), the jobs
that make them (top-level functions: they run in worker processes) and :func:`run`, which
spreads them over the workers."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
from studio.sim.cluster import work_pool
from studio.sim.physics import ModelVariant
from studio.sim.replay import Replay, line_coordinates, replay_gait
from studio.task.metrics import jump_events, windup_events
from studio.task.rollout import Rollout, record_rollout
from studio.view.report.settings import ReportSettings, RobotCase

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


def _policy_row(rollout: Rollout, robot: RobotDescription) -> Row:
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


def _job_rollout(robot_name: str, zoo: str, steps: int) -> Rollout:
    env, act, digest = policy_in_env(robot_name, ZOO / zoo / "policy.zip")
    rollout = record_rollout(env, act, seed=0, steps=steps, policy_hash=digest)
    rollout.meta["zoo"] = zoo
    return rollout


def _job_distil(
    rollout: Rollout, robot_name: str, label: str, form: Form, k: int, harmonic: bool
) -> Row:
    robot = load_robot(robot_name)
    span = float(rollout.time[-1])
    distilled = distil(rollout, robot, form=form, k=k, harmonic=harmonic, duration=span)
    return _gait_row(label, distilled.gait, robot, span)


def _job_gait(path: Path, robot_name: str, label: str, span: float) -> Row:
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


def _job_acf(robot_name: str, keyframes: int, cycles: int, span: float) -> AcfOutcome:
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


def _job_variant(
    gait: GaitFile, robot_name: str, variant: ModelVariant, span: float
) -> VariantResult:
    return replay_variant(gait, load_robot(robot_name), variant, duration=span, until=span)


# --- the run ---------------------------------------------------------------------------------


@dataclass
class RobotResults:
    case: RobotCase
    rollout: Rollout
    rows: list[Row]
    harmonic: dict[int, Row]
    independent: dict[int, Row]
    acfs: list[AcfOutcome]
    robustness: dict[str, list[VariantResult]]  # row label -> one result per variant


Progress = Callable[[int, int, str], None]


def _timed(fn: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``fn(*args)`` and the seconds it took, measured where it ran (a worker)."""
    started = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - started


# (job, s it took in its worker), one per job, in the order they finished.
Timings = list[tuple[str, float]]


class _Runner:
    """Submit jobs, wait for them, count them for the progress line and time each."""

    def __init__(self, pool: Executor, progress: Progress | None, timings: Timings) -> None:
        self.pool, self.progress, self.timings = pool, progress, timings
        self.total = self.done = 0

    def submit(self, label: str, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """``fn(*args)`` on the pool; the future of its value, its time booked as ``label``."""
        self.total += 1
        out: Future[Any] = Future()
        inner = self.pool.submit(_timed, fn, *args)

        def finished(future: Future[tuple[Any, float]]) -> None:
            self.done += 1
            error = future.exception()
            if error is not None:
                out.set_exception(error)
            else:
                value, seconds = future.result()
                self.timings.append((label, seconds))
                out.set_result(value)
            if self.progress is not None:
                self.progress(self.done, self.total, label)

        inner.add_done_callback(finished)
        return out


@dataclass(frozen=True)
class _Job:
    """A first-stage job: submitted by ``priority``, highest first, and found again by ``key``
    (case index, slot, K or position), so two cases of one robot do not collide."""

    priority: float
    key: tuple[int, str, Any]
    label: str  # what timings.csv calls it
    fn: Callable[..., Any]
    args: tuple[Any, ...]


def _distillation_jobs(
    index: int, case: RobotCase, rollout: Rollout, span: float, settings: ReportSettings
) -> list[_Job]:
    """Every first-stage job of ``case`` (the ``index``-th) after its rollout, prioritised by
    cost: ACF first, a distillation by its K (the fits' cost grows with it), a committed gait
    last."""
    robot = case.robot
    jobs = [
        _Job(
            math.inf,
            (index, "acf", cycles),
            f"{robot} ACF ×{cycles}",
            _job_acf,
            (robot, settings.acf_keyframes, cycles, span),
        )
        for cycles in case.acf_cycles
    ]
    named = (
        ("fft", f"RL + FFT (independent top-K, eq. 8), K = {settings.independent}", "fourier",
         settings.independent, False),
        ("harmonic", f"RL + harmonic K = {settings.harmonic}", "fourier", settings.harmonic, True),
        ("lsr", "RL + LSR (serpentoid, eq. 9)", "serpentoid", 1, False),
    )  # fmt: skip
    for slot, label, form, k, harmonic in named:
        args = (rollout, robot, label, form, k, harmonic)
        jobs.append(_Job(float(k), (index, slot, None), f"{robot} {label}", _job_distil, args))
    for number, (label, path) in enumerate(case.gaits):
        where = (index, "gaits", number)
        jobs.append(_Job(0.0, where, f"{robot} {label}", _job_gait, (path, robot, label, span)))
    for slot, ks, harmonic, name in (
        ("kh", settings.harmonic_ks, True, "harmonic"),
        ("ki", settings.independent_ks, False, "independent"),
    ):
        for k in ks:
            label = f"{name} K = {k}"
            args = (rollout, robot, label, "fourier", k, harmonic)
            jobs.append(_Job(float(k), (index, slot, k), f"{robot} {label}", _job_distil, args))
    return jobs


def run(
    settings: ReportSettings, progress: Progress | None = None, timings: Timings | None = None
) -> list[RobotResults]:
    """Every measurement the report shows (see the module text); each job's time in a worker
    is appended to ``timings`` when given.  The distillations go out longest first (ACF, then
    the K ablation from its largest K down, then the rest: a top-75 fit costs 45 s, a top-1
    one a second), so no worker is left with the longest job at the end."""
    # MuJoCo and torch in fresh interpreters, no fork state; or Ray's workers.
    with work_pool(settings.workers, settings.address, start_method="spawn") as pool:
        runner = _Runner(pool, progress, [] if timings is None else timings)
        started = [
            runner.submit(f"{c.robot} rollout", _job_rollout, c.robot, c.policy, settings.steps)
            for c in settings.cases
        ]
        rollouts = [future.result() for future in started]
        jobs: list[_Job] = []
        for index, (case, rollout) in enumerate(zip(settings.cases, rollouts, strict=True)):
            jobs += _distillation_jobs(index, case, rollout, float(rollout.time[-1]), settings)
        submitted = {
            job.key: runner.submit(job.label, job.fn, *job.args)
            for job in sorted(jobs, key=lambda job: -job.priority)
        }
        results = []
        for index, (case, rollout) in enumerate(zip(settings.cases, rollouts, strict=True)):
            rows = [_policy_row(rollout, load_robot(case.robot))]
            rows += [submitted[(index, slot, None)].result() for slot in ("fft", "harmonic", "lsr")]
            outcomes = [submitted[(index, "acf", cycles)].result() for cycles in case.acf_cycles]
            rows += [outcome.row for outcome in outcomes]
            rows += [submitted[(index, "gaits", i)].result() for i in range(len(case.gaits))]
            results.append(
                RobotResults(
                    case,
                    rollout,
                    rows,
                    {k: submitted[(index, "kh", k)].result() for k in settings.harmonic_ks},
                    {k: submitted[(index, "ki", k)].result() for k in settings.independent_ks},
                    outcomes,
                    {},
                )
            )
        # Robustness: every certified gait on every model variant.
        futures: dict[tuple[int, str], list[Future[VariantResult]]] = {}
        for index, result in enumerate(results):
            span = float(result.rollout.time[-1])
            for row in result.rows:
                if row.certified and row.gait is not None:
                    futures[(index, row.label)] = [
                        runner.submit(
                            f"{result.case.robot} {row.label} on {v.name}",
                            _job_variant,
                            row.gait,
                            result.case.robot,
                            v,
                            span,
                        )
                        for v in settings.variants
                    ]
        for (index, label), group in futures.items():
            results[index].robustness[label] = [f.result() for f in group]
    return results
