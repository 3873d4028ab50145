#!/usr/bin/env python3
"""Direct search's wall time, the per-cycle replay path on one process against planned replays
on the worker processes (issue target: ≥ 3× faster for 300 replays, the same result).

Both runs are ``studio.gaits.search.search`` with one budget and seed from one start gait; the
first with every replay stepped cycle by cycle (``replay_gait(planned=False)``, the path every
search took before the planned replays) and one worker, the second as ``snakegait-studio
search`` runs it now.  The table gives both walls, their ratio, and whether the two found the
same gait (its score, distance and lateral, to the bit).

    .venv/bin/python benchmarks/search_speed.py [--gait studio/zoo/gaits/eels-smooth-k4h-cma.json]
        [--robot eels] [--budget 300] [--duration 30] [--workers 2]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.extras import require
from studio.gaits import search as search_module
from studio.sim import replay as replay_module
from studio.sim.batch import available_cores


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--gait", type=Path, default=Path("studio/zoo/gaits/eels-smooth-k4h-cma.json")
    )
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--budget", type=int, default=300, help="replays per search")
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait per replay")
    parser.add_argument("--workers", type=int, default=available_cores())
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
    for label, workers, path in (("per cycle", 1, per_cycle), ("planned", args.workers, None)):
        original = replay_module.replay_gait
        if path is not None:  # the population's jobs look the name up in the module
            replay_module.replay_gait = path  # type: ignore[assignment]
        try:
            start = time.perf_counter()
            result = search_module.search(gait, robot, replace(base, workers=workers))
            wall = time.perf_counter() - start
        finally:
            replay_module.replay_gait = original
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
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
