"""``snakegait-studio report``: the paper's comparison, regenerated from the committed artefacts.

One command writes ``DIR/REPORT.md`` and its PNG figures.  Per robot, one row per
gait, every gait judged the same way — certified by :func:`studio.gaits.certify.certify` (bounds and
the closed-loop replay through the onboard guards) and measured over the RL rollout's own span
from rest (600 policy steps of 50 ms = 30 s, or less where the policy's episode ended at its
goal; a gait's span starts with its ramp-in):

* **RL policy** — the committed zoo policy's deterministic rollout (the robot description's
  2 ms physics, seed 0);
* **RL + FFT** — independent top-K frequencies (paper eq. 8) at the chosen K;
* **RL + harmonic K** — K harmonics of one fundamental;
* **RL + LSR** — the serpentoid (eq. 9) by least squares;
* **ACF** — annealed chain fitting and keyframe wave extraction (Hatton & Choset 2010,
  :mod:`studio.gaits.acf`), with its windup and jump events;
* **tuned serpentoid** — eq. 1 tuned by CMA-ES (:mod:`studio.gaits.serpentoid_tune`), committed;
* **CMA-ES** — direct search in the certified space from the distilled RL gait
  (:mod:`studio.gaits.search`), committed;
* **hand-made** — the ready open-loop gait the project started from (``gaits/``).

Then the K ablation (replayed / RL distance for harmonic K and independent K, paper fig. 7
right) with each rollout's frequency distribution (fig. 7 left), joint-angle plots of a head,
middle and tail joint (figs. 4 and 6), the ACF joints with windup and jumps marked (fig. 5),
top-down paths with the line and corridor, every certified gait replayed on the model variants
of :data:`studio.gaits.robustness.STANDARD_VARIANTS` (distance, lateral divergence, heading change,
share of the motion that is rolling), and the committed policies' training curves.

Every number comes from a run this command makes, from an artefact whose SHA-256 it prints, or
(the paper's own figures) is quoted and marked so.  The work runs in ``workers`` processes.
"""

from __future__ import annotations

import csv
import importlib.metadata
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from shared import __version__
from shared.gaiteval import coefficients, positions
from shared.gaitfile import GaitFile, load_gait
from shared.robot import RobotDescription, load_robot
from studio.errors import ConfigError
from studio.extras import require
from studio.gaits.acf import acf_gait, annealed_chain_fitting, jump_events, windup_events
from studio.gaits.certify import certify, periodic_span
from studio.gaits.distill import Form
from studio.gaits.pipeline import distil
from studio.gaits.robustness import STANDARD_VARIANTS, VariantResult, replay_variant
from studio.learn.policy import policy_in_env
from studio.sim.cluster import work_pool
from studio.sim.physics import ModelVariant
from studio.sim.replay import Replay, line_coordinates, replay_gait
from studio.task.rollout import Rollout, file_hash, record_rollout

FloatArray = npt.NDArray[np.float64]
PROJECT_ROOT = Path(__file__).resolve().parents[2]
ZOO = PROJECT_ROOT / "studio" / "zoo"

# The paper's own figures (EELS, 600 steps), quoted beside ours; nothing here re-measures them.
PAPER_EELS = {"RL + FFT (K = 75)": 3.8, "RL + LSR": 2.5}


@dataclass(frozen=True)
class RobotCase:
    """What the report compares on one robot: its committed policy and committed gaits."""

    robot: str
    policy: str  # zoo entry whose policy.zip is the RL row
    gaits: tuple[tuple[str, str], ...]  # (row label, file relative to the project root)
    # ACF runs, each the keyframe cycles it fits (1: the method as published; more: the warm
    # start carried on, where a bend-twist chain's twists reach their stops); () for none.
    acf_cycles: tuple[int, ...] = (1,)


DEFAULT_CASES = (
    RobotCase(
        "eels",
        "eels-smooth",
        (
            ("tuned serpentoid (eq. 1, CMA-ES)", "studio/zoo/gaits/eels-serpentoid-tuned.json"),
            ("CMA-ES from RL + harmonic K = 4", "studio/zoo/gaits/eels-smooth-k4h-cma.json"),
            (
                "the same, steered (bend offsets, heading hold)",
                "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json",
            ),
            (
                "CMA-ES from the line-keeping RL (zoo/eels-smooth-robust) + harmonic K = 8",
                "studio/zoo/gaits/eels-smooth-robust-k8h-cma.json",
            ),
            ("hand-made (U-joint sidewinder, K = 4)", "gaits/eels-fourier-k4h.json"),
        ),
        acf_cycles=(1, 3),
    ),
    RobotCase(
        "seels",
        "seels-straight",
        (
            ("tuned serpentoid (eq. 1, CMA-ES)", "studio/zoo/gaits/seels-serpentoid-tuned.json"),
            ("CMA-ES from RL + harmonic K = 2", "studio/zoo/gaits/seels-straight-k2h-cma.json"),
            (
                "the same, steered (yaw offsets, heading hold)",
                "studio/zoo/gaits/seels-straight-k2h-cma-steer.json",
            ),
            (
                "CMA-ES from the line-keeping RL (zoo/seels-robust) + harmonic K = 2",
                "studio/zoo/gaits/seels-robust-k2h-cma.json",
            ),
            ("hand-made (serpentoid, K = 4)", "gaits/seels-fourier-k4h.json"),
        ),
    ),
)


@dataclass(frozen=True)
class ReportSettings:
    cases: tuple[RobotCase, ...] = DEFAULT_CASES
    steps: int = 600  # policy steps of the RL rollout
    harmonic: int = 4  # the chosen harmonic K (the paper-formulation evaluation's)
    independent: int = 8  # the chosen independent top-K
    harmonic_ks: tuple[int, ...] = tuple(range(1, 17))
    independent_ks: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 75)
    variants: tuple[ModelVariant, ...] = STANDARD_VARIANTS
    acf_keyframes: int = 16
    workers: int = 2
    # Ray instead of local processes (studio.sim.cluster): "local" or a cluster's head address.
    address: str | None = None

    def __post_init__(self) -> None:
        if self.steps < 2 or self.workers < 1 or self.acf_keyframes < 3:
            raise ConfigError("steps ≥ 2, workers ≥ 1 and acf_keyframes ≥ 3, please")
        if not self.cases:
            raise ConfigError("no robots to report on")


# A configuration small enough for a test: every section, every figure, in about a minute.
QUICK = ReportSettings(
    steps=80,
    harmonic_ks=(1, 2),
    independent_ks=(2,),
    variants=(STANDARD_VARIANTS[0], STANDARD_VARIANTS[1]),
    acf_keyframes=6,
)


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


def _job_gait(path: str, robot_name: str, label: str, span: float) -> Row:
    return _gait_row(label, load_gait(PROJECT_ROOT / path), load_robot(robot_name), span)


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


# --- figures ---------------------------------------------------------------------------------


def _pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend (imported on first use: the backend
    must be chosen before pyplot is imported, and only the figures need it)."""
    require("matplotlib").use("Agg")
    return require("matplotlib.pyplot")


def _save(fig: Any, out: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    _pyplot().close(fig)
    return name


def _ratio(row: Row, reference: float) -> float:
    return row.distance / reference if row.certified else math.nan


def figure_ablation(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    reference = result.rows[0].distance
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    t, q = result.rollout.setpoint_time, result.rollout.setpoint
    q = q - q.mean(axis=0)
    dt = float(np.median(np.diff(t)))
    amplitude = 2.0 * np.abs(np.fft.rfft(q, axis=0)) / q.shape[0]
    freqs = np.fft.rfftfreq(q.shape[0], dt)
    keep = freqs <= 6.0
    left.plot(freqs[keep], amplitude[keep].mean(axis=1))
    left.set(
        xlabel="frequency (Hz)",
        ylabel="mean amplitude over joints (rad)",
        title=f"{result.case.robot}: frequency distribution of the RL set-points",
    )
    for name, rows in (("harmonic", result.harmonic), ("independent", result.independent)):
        ks = sorted(rows)
        right.plot(ks, [_ratio(rows[k], reference) for k in ks], "o-", label=name)
    right.axhline(1.0, color="grey", lw=0.8)
    right.axhline(0.95, color="grey", lw=0.8, ls="--", label="0.95 (the distillation goal)")
    right.set_xscale("log")
    right.set(
        xlabel="K",
        ylabel="replayed distance / RL distance (certified only)",
        title=f"{result.case.robot}: K ablation",
    )
    right.legend()
    return _save(fig, out, f"{result.case.robot}-k-ablation.png")


def _joints_shown(robot: RobotDescription) -> list[int]:
    """A head, a middle and a tail joint; on a bend-twist chain, bends (they carry the wave)."""
    kinds = [j.kind for j in robot.joints]
    pick = [i for i, k in enumerate(kinds) if k == "bend"] or list(range(robot.n_joints))
    return [pick[0], pick[len(pick) // 2], pick[-1]]


def figure_joints(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    robot = load_robot(result.case.robot)
    shown = _joints_shown(robot)
    fig, axes = plt.subplots(len(shown), 1, figsize=(11, 2.4 * len(shown)), sharex=True)
    rows = result.rows[:4]  # RL, FFT, harmonic, LSR
    for ax, j in zip(axes, shown, strict=True):
        for row in rows:
            ax.plot(row.time, row.commanded[:, j], lw=1.0, label=row.label)
        ax.set(ylabel=f"{robot.joints[j].name} (rad)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set(xlabel="time (s)")
    fig.suptitle(f"{robot.name}: commanded joint angles, RL and its formulas")
    return _save(fig, out, f"{robot.name}-joints.png")


def figure_acf(result: RobotResults, acf: AcfOutcome, out: Path) -> str:
    plt = _pyplot()
    robot = load_robot(result.case.robot)
    counts = np.zeros(robot.n_joints)
    for j, _ in acf.windup + acf.jumps:
        counts[j] += 1
    shown = list(np.argsort(-counts, kind="stable")[:3])
    fig, axes = plt.subplots(len(shown), 1, figsize=(11, 2.4 * len(shown)), sharex=True)
    for ax, j in zip(axes, shown, strict=True):
        ax.plot(acf.t, acf.q[:, j], lw=1.0, label="keyframe waves")
        ax.plot(acf.keyframe_t, acf.keyframe_q[:, j], "k.", label="keyframes")
        for joint, at in acf.windup:
            if joint == j:
                ax.axvline(at, color="red", lw=0.8)
        for joint, at in acf.jumps:
            if joint == j:
                ax.axvline(at, color="orange", lw=0.8, ls="--")
        lower, upper = robot.joints[j].position_limit
        ax.axhline(lower, color="grey", lw=0.6)
        ax.axhline(upper, color="grey", lw=0.6)
        ax.set(ylabel=f"{robot.joints[j].name} (rad)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set(xlabel="time (s)  (red: windup at a stop, orange dashed: jump)")
    cycles = "" if acf.cycles == 1 else f", keyframes fitted over {acf.cycles} cycles"
    fig.suptitle(f"{robot.name}: annealed chain fitting{cycles}, windup and jumps")
    suffix = "" if acf.cycles == 1 else f"-{acf.cycles}-cycles"
    return _save(fig, out, f"{robot.name}-acf{suffix}.png")


def figure_paths(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    corridor = float(result.rollout.meta.get("corridor", 2.0))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    for row in result.rows:
        ax.plot(row.path[:, 0], row.path[:, 1], lw=1.0, label=row.label)
    ax.axhline(0.0, color="black", lw=0.8)
    for side in (-corridor, corridor):
        ax.axhline(side, color="grey", lw=0.8, ls="--")
    ax.set(
        xlabel="along the line (m)",
        ylabel="across (m)",
        title=f"{result.case.robot}: paths from above (line, {corridor} m corridor)",
    )
    ax.set_ylim(-3 * corridor, 3 * corridor)
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, out, f"{result.case.robot}-paths.png")


def figure_training(cases: Sequence[RobotCase], out: Path) -> str:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for case in cases:
        with (ZOO / case.policy / "learning_curve.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        steps = [float(r["timesteps"]) for r in rows]
        axes[0].plot(steps, [float(r["distance"]) for r in rows], label=f"zoo/{case.policy}")
        axes[1].plot(
            steps, [float(r["lateral_divergence"]) for r in rows], label=f"zoo/{case.policy}"
        )
        if rows and "distilled_distance" in rows[0]:
            axes[0].plot(
                steps,
                [float(r["distilled_distance"] or "nan") for r in rows],
                ls="--",
                label=f"zoo/{case.policy}: certified K = 4 replay",
            )
    axes[0].set(
        xlabel="timesteps", ylabel="distance along the line (m)", title="evaluation rollouts"
    )
    axes[1].set(xlabel="timesteps", ylabel="lateral divergence (m)", yscale="log")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    return _save(fig, out, "training-curves.png")


# --- the document ----------------------------------------------------------------------------


def _machine() -> str:
    """CPU model and the numeric libraries' versions: the RL rows depend on them."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = []
    for name in ("numpy", "torch", "mujoco"):
        try:
            versions.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            continue
    return f"{model}, {os.cpu_count()} cores; {', '.join(versions)}"


MACHINE_NOTE = (
    "Which rows depend on the machine: those of the RL policy's rollout — the policy row, its "
    "distillations and the K ablation. On one machine they repeat to the last digit (the "
    "rollout of `zoo/eels-smooth` is bit-identical run after run, with 1 or 2 torch threads), "
    "but torch's CPU kernels differ in the last bits between CPU models, and the contact "
    "dynamics amplify that: the same rollout went 38.72 m on the VM of 2026-12-15 and 38.70 m "
    "on that of 2026-12-20, and the fits downstream of it moved by up to 0.2 of the RL "
    "distance. The other rows replay committed formulas, with no policy in the loop."
)


def _commit() -> str:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=PROJECT_ROOT,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            check=False,
            cwd=PROJECT_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return done.stdout.strip() + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"


def _f(value: float, digits: int = 2) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}f}"


def _yes(value: bool | None, why: str) -> str:
    if value is None:
        return "— (a policy)"
    return "yes" if value else f"**no**: {why.split(': ', maxsplit=1)[0]}"


def _table(result: RobotResults) -> list[str]:
    span = float(result.rollout.time[-1])
    reference = result.rows[0].distance
    ended = "; the episode ended at its goal" if "goal" in str(result.rollout.meta["end"]) else ""
    lines = [
        f"Span: {span:.2f} s from rest ({result.rollout.steps} policy steps{ended}).",
        "",
        "| gait | distance (m) | / RL | speed (m/s) | lateral max / final (m) | windup | jumps "
        "| peak torque (N·m) | max \\|twist\\| (rad) | certified |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in result.rows:
        lines.append(
            f"| {row.label} | {_f(row.distance)} | {_f(row.distance / reference, 3)} "
            f"| {_f(row.speed, 3)} | {_f(row.lateral_max)} / {_f(row.lateral_final)} "
            f"| {row.windup} | {row.jumps} | {_f(row.peak_torque, 1)} | {_f(row.max_twist)} "
            f"| {_yes(row.certified, row.why)} |"
        )
    if result.case.robot == "eels":
        lines += [
            "",
            "The paper's EELS figures (quoted, 600 steps, its own simulator): "
            + ", ".join(f"{k} {v} m" for k, v in PAPER_EELS.items())
            + " (LSR 66 % of FFT).",
        ]
    return lines


def _ablation_table(result: RobotResults) -> list[str]:
    reference = result.rows[0].distance
    lines = ["| K | " + " | ".join(str(k) for k in sorted(result.harmonic)) + " |"]
    lines.append("|---" * (len(result.harmonic) + 1) + "|")
    lines.append(
        "| harmonic | "
        + " | ".join(_f(_ratio(result.harmonic[k], reference), 3) for k in sorted(result.harmonic))
        + " |"
    )
    lines += ["", "| K | " + " | ".join(str(k) for k in sorted(result.independent)) + " |"]
    lines.append("|---" * (len(result.independent) + 1) + "|")
    lines.append(
        "| independent | "
        + " | ".join(
            _f(_ratio(result.independent[k], reference), 3) for k in sorted(result.independent)
        )
        + " |"
    )
    lines += ["", "— : the fit did not certify (its first reason is in the data file)."]
    return lines


def _robustness_table(result: RobotResults, variants: Sequence[ModelVariant]) -> list[str]:
    if not result.robustness:
        return ["No gait certified, so none was replayed on the model variants."]
    names = [v.name for v in variants]
    lines = [
        "Distance along the line (m) / lateral divergence (m) / body heading change (°); "
        "✗ where the replay diverged or the executor's tracking fault tripped.",
        "",
        "| gait | " + " | ".join(names) + " | worst distance | worst lateral | rolling share |",
        "|---" * (len(names) + 4) + "|",
    ]
    for label, results in result.robustness.items():
        cells = [
            f"{r.distance:.1f} / {r.lateral_max:.2f} / {math.degrees(r.heading_change):.0f}"
            + ("" if r.completed else " ✗")
            for r in results
        ]
        least = min(results, key=lambda r: r.distance)
        most = max(results, key=lambda r: r.lateral_max)
        lines.append(
            f"| {label} | " + " | ".join(cells) + f" | {least.distance:.1f} ({least.variant}) "
            f"| {most.lateral_max:.2f} ({most.variant}) | {results[0].rolling_share:.2f} |"
        )
    lines += [
        "",
        "Rolling share (nominal model, `studio.gaits.robustness.rolling_share`): the share of the "
        "links' ground speed that their spin about their own axes would give by rolling.",
    ]
    return lines


def _costs(settings: ReportSettings) -> list[str]:
    """What the committed policies and gaits cost to make (``studio/zoo/gaits/costs.json``)."""
    path = ZOO / "gaits" / "costs.json"
    if not path.exists():
        return []
    costs = json.loads(path.read_text())
    lines = [
        "## What each method cost",
        "",
        f"From `studio/zoo/gaits/costs.json` (`{file_hash(path)}`), measured when the artefacts "
        "were made; RL's figures are both training stages of the committed policy.",
        "",
        "| artefact | method | evaluations | wall | cores |",
        "|---|---|---|---|---|",
    ]
    wanted = {c.policy for c in settings.cases}
    names = {Path(p).name for c in settings.cases for _, p in c.gaits}
    for group, keep in (("policies", wanted), ("gaits", names)):
        for name, cost in costs.get(group, {}).items():
            if name in keep:
                lines.append(
                    f"| `{name}` | {cost['method']} | {cost['evaluations']:,} {cost['unit']} "
                    f"| {cost['wall_s'] / 60:.1f} min | {cost['cores']} |"
                )
    return [*lines, ""]


def _artefacts(settings: ReportSettings) -> list[str]:
    lines = ["| artefact | SHA-256 |", "|---|---|"]
    for case in settings.cases:
        paths = [f"studio/zoo/{case.policy}/policy.zip"] + [p for _, p in case.gaits]
        for path in paths:
            lines.append(f"| `{path}` | `{file_hash(PROJECT_ROOT / path)}` |")
    return lines


def write_report(
    results: Sequence[RobotResults], settings: ReportSettings, out: Path, wall_s: float
) -> Path:
    """``out/REPORT.md`` and its figures from ``results``; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, list[str]] = {}
    for result in results:
        names = [
            figure_ablation(result, out),
            figure_joints(result, out),
            figure_paths(result, out),
        ]
        names += [figure_acf(result, acf, out) for acf in result.acfs]
        figures[result.case.robot] = names
    training = figure_training(settings.cases, out)
    lines = [
        "# snakegait: the paper's comparison, regenerated",
        "",
        f"Generated by `snakegait-studio report` (studio {__version__}), commit {_commit()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, in {wall_s:.0f} s with "
        + (
            f"{settings.workers} worker processes"
            if settings.address is None
            else f"its jobs on Ray ({settings.address})"
        )
        + ". Rollouts: seed 0, deterministic, the robot "
        "description's 2 ms physics. Every gait is certified by `studio.gaits.certify` and "
        "measured "
        "over the RL rollout's span from rest (a gait's span starts with its ramp-in). "
        "Windup: a commanded twist reaching its ±2π stop; jumps: a commanded change larger "
        "than the set-point rate limit allows over its interval (for ACF: between keyframes; "
        "for the RL policy: between its 50 ms steps, before the executor's rate guard, which "
        "clamps them).",
        "",
        f"Machine: {_machine()}. {MACHINE_NOTE}",
        "",
        "## Artefacts",
        "",
        *_artefacts(settings),
        "",
        *_costs(settings),
    ]
    for result in results:
        robot = result.case.robot
        lines += ["", f"## {robot}", "", *_table(result), ""]
        for acf in result.acfs:
            lines += [
                f"ACF over {acf.cycles} keyframe cycle{'s' if acf.cycles > 1 else ''} "
                f"({settings.acf_keyframes} keyframes each, each warm-started from the one "
                f"before): mean RMS distance of the chain to the backbone "
                f"{acf.residual:.2g} m; {len(acf.windup)} windup and {len(acf.jumps)} "
                "jump events in its keyframe waves. Its row's gait is the harmonic K = 4 fit of "
                "those waves, projected into the limits: a periodic formula cannot carry a twist "
                "that keeps winding, so a certified ACF row has lost what wound up.",
                "",
            ]
        lines += [f"### {robot}: K ablation", "", *_ablation_table(result), ""]
        lines += [f"### {robot}: robustness to the model", ""]
        lines += [*_robustness_table(result, settings.variants), ""]
        lines += [f"### {robot}: figures", ""]
        lines += [f"![{name}]({name})" for name in figures[robot]]
    lines += ["", "## Training curves of the committed policies", "", f"![{training}]({training})"]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def figure_files(out: Path) -> list[Path]:
    """The figure files ``out/REPORT.md`` names, in order."""
    text = (out / "REPORT.md").read_text()
    names = [part.split(")")[0] for part in text.split("](")[1:]]
    return [out / name for name in names if name.endswith(".png")]


def main_report(out: Path, quick: bool, workers: int, address: str | None = None) -> int:
    settings = replace(QUICK if quick else ReportSettings(), workers=workers, address=address)
    started = time.monotonic()

    def progress(done: int, total: int, _: str) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(
            f"\rreport: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} jobs, "
            f"{time.monotonic() - started:.0f} s"
        )
        sys.stderr.flush()

    timings: Timings = []
    results = run(settings, progress, timings)
    sys.stderr.write("\n")
    path = write_report(results, settings, out, time.monotonic() - started)
    write_timings(timings, out / "timings.csv")
    busy = sum(seconds for _, seconds in timings)
    slowest = ", ".join(
        f"{label} {seconds:.0f} s" for label, seconds in sorted(timings, key=lambda t: -t[1])[:3]
    )
    print(
        f"wrote {path} and {len(figure_files(out))} figures in {time.monotonic() - started:.0f} s "
        f"({busy:.0f} s of jobs; the slowest: {slowest}; every job in timings.csv)"
    )
    return 0


def write_timings(timings: Timings, path: Path) -> None:
    """``path`` as CSV: job, seconds it took in its worker, slowest first."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["job", "seconds"])
        for label, seconds in sorted(timings, key=lambda t: -t[1]):
            writer.writerow([label, f"{seconds:.3f}"])
