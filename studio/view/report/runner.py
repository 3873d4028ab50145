"""Running the report's measurements: its jobs (``studio.view.report.measure``) spread over
worker processes or Ray, longest first, each timed where it ran; :func:`run` gives every
robot's results."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from typing import Any

from shared.robot import load_robot
from studio.gaits.robustness import VariantResult
from studio.sim.cluster import work_pool
from studio.task.rollout import Rollout
from studio.view.report.measure import (
    RobotResults,
    job_acf,
    job_distil,
    job_gait,
    job_rollout,
    job_variant,
    policy_row,
)
from studio.view.report.settings import ReportSettings, RobotCase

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
            job_acf,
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
        jobs.append(_Job(float(k), (index, slot, None), f"{robot} {label}", job_distil, args))
    for number, (label, path) in enumerate(case.gaits):
        where = (index, "gaits", number)
        jobs.append(_Job(0.0, where, f"{robot} {label}", job_gait, (path, robot, label, span)))
    for slot, ks, harmonic, name in (
        ("kh", settings.harmonic_ks, True, "harmonic"),
        ("ki", settings.independent_ks, False, "independent"),
    ):
        for k in ks:
            label = f"{name} K = {k}"
            args = (rollout, robot, label, "fourier", k, harmonic)
            jobs.append(_Job(float(k), (index, slot, k), f"{robot} {label}", job_distil, args))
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
            runner.submit(f"{c.robot} rollout", job_rollout, c.robot, c.policy, settings.steps)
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
            rows = [policy_row(rollout, load_robot(case.robot))]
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
                            job_variant,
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
