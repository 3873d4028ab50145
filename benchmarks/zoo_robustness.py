#!/usr/bin/env python3
"""How far a zoo policy's recorded figures carry off its one deterministic rollout.

Each zoo entry's metrics come from a single rollout: flat ground, µ = 1, the line along the
start pose.  This rolls each policy out again, ``--seeds`` times, with the ground-and-link
friction drawn from ``--friction LOW HIGH`` and the start yaw drawn uniformly (the env's
``[env.randomisation]`` ``friction_range`` / ``start_yaw``; the line turns with the robot), and
prints the counting speed, the lateral divergence of each rollout, and how many pass the
sidewinding gates and the 0.5 m divergence target.

    .venv/bin/python benchmarks/zoo_robustness.py [--entries eels eels-straight ...]
        [--runs DIR ...] [--robot eels] [--seeds 5] [--first-seed 0] [--friction 0.8 1.2]

``--runs`` checks training run folders (``snakegait-studio train --out DIR``: their
``config.toml`` and kept ``best_policy.zip``, for ``--robot``) the same way, e.g. a recipe re-run
before it goes into the zoo.  Every row also gives the nominal rollout (µ = 1, yaw 0, the
description's physics step): the distance in its steps and whether it passes the gates.

Seeds ``--first-seed`` … + ``--seeds`` − 1.  Training's evaluations (``[train] eval_draws``) draw
with seeds 1, 2, 3, …, so a policy kept on them has seen three of the default five draws:
``--first-seed 100`` gives draws no training run selected on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from stable_baselines3 import PPO

from studio.learn.evaluation import deterministic_report
from studio.task import LineFollowConfig
from studio.task.config import RandomisationConfig

ZOO = Path(__file__).resolve().parents[1] / "studio" / "zoo"
TARGET_DIVERGENCE = 0.5  # m, the RL issue's limit


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--entries", nargs="*", default=sorted(p.parent.name for p in ZOO.glob("*/policy.zip"))
    )
    parser.add_argument(
        "--runs", nargs="*", default=[], type=Path, help="training run folders to check too"
    )
    parser.add_argument("--robot", default="eels", help="the robot of --runs (default eels)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--friction", type=float, nargs=2, default=(0.8, 1.2))
    args = parser.parse_args()
    low, high = args.friction
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(
        f"# {args.seeds} rollouts each (seeds {seeds.start}-{seeds.stop - 1}), "
        f"friction U({low}, {high}), start yaw U(-π, π)"
    )
    print(
        "| entry | counting speed, m/s | distance, m | lateral divergence, m | gates pass "
        "| ≤ 0.5 m | nominal: distance, m, gates |"
    )
    print("|---|---|---|---|---|---|---|")
    checked = [
        (name, ZOO / name / "policy.zip", json.loads((ZOO / name / "metrics.json").read_text()))
        for name in args.entries
    ]
    checked += [(str(run), run / "best_policy.zip", {"robot": args.robot}) for run in args.runs]
    for name, policy, metrics in checked:
        robot = metrics["robot"]
        nominal_config = dataclasses.replace(
            LineFollowConfig.from_toml(policy.parent / "config.toml"),
            randomisation=RandomisationConfig(),
            physics_dt=0.0,  # the description's step, whatever step training used
        )
        config = dataclasses.replace(
            nominal_config,
            randomisation=RandomisationConfig(start_yaw=True, friction_range=(low, high)),
        )
        model = PPO.load(policy, device="cpu")
        nominal = deterministic_report(model, robot, nominal_config, 0)
        reports = [deterministic_report(model, robot, config, seed) for seed in seeds]
        speeds = [r.counting_speed for r in reports]
        lateral = [r.lateral_divergence for r in reports]
        passing = sum(r.passes for r in reports)
        within = sum(d <= TARGET_DIVERGENCE for d in lateral)
        print(
            f"| {name} | {min(speeds):.3f}–{max(speeds):.3f} "
            f"| {min(r.distance for r in reports):.2f}–{max(r.distance for r in reports):.2f} "
            f"| {' '.join(f'{d:.2f}' for d in lateral)} "
            f"| {passing}/{args.seeds} | {within}/{args.seeds} "
            f"| {nominal.distance:.2f}, {'pass' if nominal.passes else 'fail'} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
