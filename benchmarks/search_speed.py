#!/usr/bin/env python3
"""Direct search's wall time, the per-cycle replay path on one process against planned replays
on the worker processes (issue target: ≥ 3× faster for 300 replays, the same result).

Both runs are ``studio.gaits.search.search`` with one budget and seed from one start gait; the
first with every replay stepped cycle by cycle (``replay_gait(planned=False)``, the path every
search took before the planned replays) and one worker, the second as ``snakegait-studio
search`` runs it now.  The table gives both walls, their ratio, and whether the two found the
same gait (its score, distance and lateral, to the bit).

Then the ceiling the physics sets: the same gait's whole replay stepped cycle by cycle against
planned, alone in this process, in turn (``--repeats`` pairs, medians), and the share of the full
replays' cycles the planned search stepped (a candidate that already fails stops early).  With
every worker busy all along, the planned search can be at most ``workers × (per-cycle replay /
planned replay) ÷ that share`` times faster than the per-cycle one: the bound for this machine,
beside the speed-up measured.  Once the planned replay runs at bare ``mj_step`` speed, only more
cores (or cheaper physics, which would change the result) raise it.

    .venv/bin/python benchmarks/search_speed.py [--gait studio/zoo/gaits/eels-smooth-k4h-cma.json]
        [--robot eels] [--budget 300] [--duration 30] [--workers 2] [--repeats 5]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from shared.gaitfile import GaitFile, load_gait
from shared.robot import RobotDescription, load_robot
from studio.extras import require
from studio.gaits import search as search_module
from studio.sim import replay as replay_module
from studio.sim.batch import available_cores
from studio.sim.physics import SnakePhysics
from studio.sim.planned import schedule_cycles
from studio.sim.replay import DEFAULT_DURATION


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--gait", type=Path, default=Path("studio/zoo/gaits/eels-smooth-k4h-cma.json")
    )
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--budget", type=int, default=300, help="replays per search")
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait per replay")
    parser.add_argument("--workers", type=int, default=available_cores())
    parser.add_argument(
        "--repeats", type=int, default=5, help="pairs of single replays timed for the ceiling"
    )
    args = parser.parse_args()
    gait, robot = load_gait(args.gait), load_robot(args.robot)
    require("cma")  # its import (scipy.stats, seconds) outside both timings
    base = search_module.SearchSettings(budget=args.budget, duration=args.duration)
    print(
        f"# {platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"{args.gait.name} on {args.robot}, {args.budget} replays of {args.duration:g} s"
    )
    print("| replays | processes | wall, s | replays/s | best score | distance, m | lateral, m |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    per_cycle = functools.partial(replay_module.replay_gait, planned=False)
    stepped = {"cycles": 0, "full": 0}
    command_dt = SnakePhysics(robot).command_dt  # the replays' command period, to its float
    population = search_module.replay_population

    def counting(
        jobs: Sequence[replay_module.ReplayJob], *args: Any, **kwargs: Any
    ) -> list[replay_module.Replay]:
        replays = population(jobs, *args, **kwargs)
        stepped["cycles"] += sum(len(r.time) - 1 for r in replays)
        stepped["full"] += sum(_full_cycles(job, command_dt) for job in jobs)
        return replays

    for label, workers, path in (("per cycle", 1, per_cycle), ("planned", args.workers, None)):
        original = replay_module.replay_gait
        if path is not None:  # the population's jobs look the name up in the module
            replay_module.replay_gait = path  # type: ignore[assignment]
        else:  # the main process gets every replay back: count the cycles they stepped
            search_module.replay_population = counting  # type: ignore[assignment]
        try:
            start = time.perf_counter()
            result = search_module.search(gait, robot, replace(base, workers=workers))
            wall = time.perf_counter() - start
        finally:
            replay_module.replay_gait = original
            search_module.replay_population = population
        best = result.best
        rows.append((wall, best))
        print(
            f"| {label} | {workers} | {wall:.1f} | {result.evaluations / wall:.2f} "
            f"| {best.score:.6f} | {best.distance:.6f} | {best.lateral:.6f} |",
            flush=True,
        )
    (slow, slow_best), (fast, fast_best) = rows
    same = slow_best == fast_best
    print(f"\nspeed-up {slow / fast:.2f}×; same best candidate: {'yes' if same else 'NO'}")
    cycle_s, planned_s, ratios = _single_replays(gait, robot, args.duration, args.repeats)
    ratio = statistics.median(ratios)
    share = stepped["cycles"] / stepped["full"]
    ceiling = args.workers * ratio / share
    print(
        f"\nOne replay alone ({args.repeats} pairs in turn): per cycle {cycle_s:.3f} s, planned "
        f"{planned_s:.3f} s (medians); per cycle / planned {ratio:.2f}× (median of the pairs, "
        f"{min(ratios):.2f}–{max(ratios):.2f}); the planned search stepped {share:.3f} of its "
        f"replays' cycles.\nCeiling on {args.workers} processes, every one busy all along: "
        f"{args.workers} × {ratio:.2f} ÷ {share:.3f} = {ceiling:.2f}× "
        f"({args.workers * min(ratios) / share:.2f}–{args.workers * max(ratios) / share:.2f}× "
        f"over the pairs); measured {slow / fast:.2f}×."
    )
    return 0 if same else 1


def _full_cycles(job: replay_module.ReplayJob, dt: float) -> int:
    """The command cycles of ``job``'s whole replay (its schedule, as the replay runs it)."""
    gait, duration, _ = job
    if duration is None:
        duration = gait.duration if isinstance(gait.duration, float) else DEFAULT_DURATION
    return sum(1 for _ in schedule_cycles(gait, duration, dt))


def _single_replays(
    gait: GaitFile, robot: RobotDescription, duration: float, repeats: int
) -> tuple[float, float, list[float]]:
    """Median wall of one whole replay of ``gait`` cycle by cycle and planned, in turn, here, and
    each pair's ratio (per cycle / planned: a pair shares the machine's speed of its moment)."""
    timings: dict[bool, list[float]] = {False: [], True: []}
    replay_module.replay_gait(gait, robot, duration)  # the model's first build outside them
    for _ in range(repeats):
        for planned in (False, True):
            start = time.perf_counter()
            replay_module.replay_gait(gait, robot, duration, planned=planned)
            timings[planned].append(time.perf_counter() - start)
    ratios = [slow / fast for slow, fast in zip(timings[False], timings[True], strict=True)]
    return statistics.median(timings[False]), statistics.median(timings[True]), ratios


if __name__ == "__main__":
    raise SystemExit(main())
