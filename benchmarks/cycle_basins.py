#!/usr/bin/env python3
"""Which cycle a formula settles into: its cruise from many nearly equal starts.

    .venv/bin/python benchmarks/cycle_basins.py GAIT.json [--robot eels] [--factor 1.3 ...]
        [--shift 0 0.25 0.5 0.75] [--starts 6] [--nudge 1e-5] [--duration 30] [--seed 0]

For each retime factor (``studio.gaits.retime``; 1 keeps the gait's own frequencies) and each
start (``--shift``: a fraction of the retimed gait's fundamental period by which its formula is
started on, ``retime --shift``), replays the gait open loop as it is and ``--starts`` times with
every joint's offset moved by a normal draw of ``--nudge`` rad, and prints each run's cruise: the
chassis's straight displacement over the last two thirds of RUNNING per second (m/s).  A formula
with one cycle cruises the same from every start; one with two splits into two groups, and
which group a start falls into is chaos (1e-5 rad decides it), so only a start from which every
nudged copy lands in one group makes that cycle the gait's.  The candidates are not certified
(``retime`` certifies what it writes).  Measured with it: ``docs/results.md``, "where a bistable
formula starts".
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from shared.gaiteval import coefficients
from shared.gaitfile import GaitFile, load_gait
from shared.robot import RobotDescription, load_robot
from studio.gaits.retime import retimed
from studio.sim.replay import replay_gait

GROUP_GAP = 0.05  # m/s between two cruises that belong to different cycles


def cruise(gait: GaitFile, robot: RobotDescription, duration: float) -> float:
    """m/s: the chassis's straight displacement over the last two thirds of RUNNING, per s."""
    replay = replay_gait(gait, robot, duration=duration)
    rows = np.flatnonzero(replay.phase == "RUNNING")
    if len(rows) < 3:
        return math.nan
    first, last = rows[len(rows) // 3], rows[-1]
    path = replay.chassis_origin[last, :2] - replay.chassis_origin[first, :2]
    return float(np.linalg.norm(path) / (replay.time[last] - replay.time[first]))


def nudged(gait: GaitFile, rng: np.random.Generator, size: float) -> GaitFile:
    """``gait`` with every joint's offset moved by a normal draw of ``size`` rad."""
    joints = tuple(
        joint.model_copy(update={"offset": joint.offset + float(rng.normal(0.0, size))})
        for joint in gait.form.joints
    )
    return gait.model_copy(update={"form": gait.form.model_copy(update={"joints": joints})})


def groups(values: list[float]) -> str:
    """The cruises split wherever two sorted neighbours lie more than GROUP_GAP apart."""
    ordered = sorted(v for v in values if math.isfinite(v))
    if not ordered:
        return "—"
    parts, current = [], [ordered[0]]
    for value in ordered[1:]:
        if value - current[-1] > GROUP_GAP:
            parts.append(current)
            current = []
        current.append(value)
    parts.append(current)
    return " | ".join(f"{len(p)} at {p[0]:.2f}–{p[-1]:.2f}" for p in parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path, help="a fourier gait .json")
    parser.add_argument("--robot", help="bundled name (default: the gait's robot)")
    parser.add_argument("--factor", type=float, nargs="+", default=[1.0], help="retime factors")
    parser.add_argument(
        "--shift",
        type=float,
        nargs="+",
        default=[0.0, 0.25, 0.5, 0.75],
        help="starts, as fractions of the retimed gait's fundamental period",
    )
    parser.add_argument("--starts", type=int, default=6, help="nudged copies per start")
    parser.add_argument("--nudge", type=float, default=1e-5, help="rad of offset, per joint")
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.starts < 0 or not (math.isfinite(args.nudge) and args.nudge >= 0.0):
        parser.error("--starts and --nudge must not be negative")
    gait = load_gait(args.gait)
    robot_name = args.robot or gait.robot.name
    robot = load_robot(robot_name)
    began = time.perf_counter()
    print(
        f"# {args.gait.name} on {robot_name}: open loop, {args.duration:g} s of gait; each start "
        f"as it is and {args.starts} times with offsets nudged by {args.nudge:g} rad"
    )
    print("| factor | start, of a period (s) | cruise m/s: as it is, then nudged | groups |")
    print("|---|---|---|---|")
    for factor in args.factor:
        c = coefficients(retimed(gait, robot, factor)[0])
        period = 1.0 / float(c.frequency_hz[c.amplitude > 0].min())  # the fundamental's
        for fraction in args.shift:
            start, _ = retimed(gait, robot, factor, fraction * period)
            start = start.model_copy(update={"certificate": None})
            rng = np.random.default_rng(args.seed)
            runs = [cruise(start, robot, args.duration)]
            runs += [
                cruise(nudged(start, rng, args.nudge), robot, args.duration)
                for _ in range(args.starts)
            ]
            listed = " ".join(f"{v:.2f}" for v in runs)
            print(
                f"| {factor:g} | {fraction:g} ({fraction * period:.3f}) | {listed} "
                f"| {groups(runs)} |",
                flush=True,
            )
    print(f"# {time.perf_counter() - began:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
