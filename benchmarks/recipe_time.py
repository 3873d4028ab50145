#!/usr/bin/env python3
"""The three-stage ``zoo/eels-smooth-robust`` recipe re-run from scratch, timed, and its last
policy checked against the zoo entry's bar (issue target: the bar met in ≤ 30 min on 2 cores).

The stages are the zoo entry's (``smooth`` from the hand-made warm start, ``smooth-straight``
from stage 1's last checkpoint, ``smooth-robust`` from stage 2's kept policy), each trained
by ``snakegait-studio train`` in its own process with the committed config and the stage's
budget (1.4 M, 1.3 M and 1.5 M steps, where the zoo's stages were stopped or kept), changed only
in how the copies are stepped: ``--n-envs`` copies on the native batch (``[train] vec_env =
"batch"``), ``--n-steps`` each per PPO update and ``--batch-size`` samples a minibatch.  The
defaults, 64 × 64 and 1,024, keep the committed configs' 20 gradient steps per update on twice
their samples.  (64 × 32, the configs' 2,048 samples per update, was tried first: its stage 1
stood still, 0.6–0.9 m in 600 steps by 0.9 M steps, where the zoo's went 6–9 m.)

The bar (``studio/zoo/eels-smooth-robust/README.md``): ≥ 21 m in the 600-step nominal rollout
(µ = 1, yaw 0, the description's physics step) with the sidewinding gates passing, and within
0.5 m of the line in ≥ 4 of 5 draws of ``benchmarks/zoo_robustness.py`` (µ ~ U(0.8, 1.2), the
start yaw; seeds 0–4), here also on seeds 100–104 and 200–204, which nothing selected on.

    .venv/bin/python benchmarks/recipe_time.py --out DIR [--n-envs 64] [--n-steps 64]
        [--batch-size 1024] [--budgets 1400000 1300000 1500000] [--seed 0]

DIR gets each stage's config and run folder (``stage1`` …), and ``recipe.md`` with the table.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from stable_baselines3 import PPO

from studio.learn.config import ExperimentConfig, config_path
from studio.learn.evaluation import deterministic_report
from studio.sim.batch import available_cores
from studio.task.config import RandomisationConfig

ROBOT = "eels"
STAGES = ("smooth", "smooth-straight", "smooth-robust")
BAR_DISTANCE = 21.0  # m in the 600-step nominal rollout
BAR_LATERAL = 0.5  # m
BAR_WITHIN = 4  # of 5 draws
SEED_SETS = (0, 100, 200)


def stage_config(
    name: str, args: argparse.Namespace, budget: int, init: Path | None
) -> ExperimentConfig:
    """The committed stage ``name`` with the copies, the update size and the budget of this
    re-run, and ``init`` as its starting policy (None: the config's own start)."""
    config = ExperimentConfig.load(config_path(name), ROBOT)
    ppo = replace(config.ppo, n_envs=args.n_envs, n_steps=args.n_steps, batch_size=args.batch_size)
    train = replace(config.train, vec_env="batch", total_timesteps=budget)
    if init is not None:
        train = replace(train, init_policy=str(init.resolve()))
    return replace(config, ppo=ppo, train=train)


def kept(run: Path) -> Path:
    """The policy a run kept (``best_policy.zip``), or, said aloud, its last checkpoint where its
    evaluations kept none (a budget too small for any to pass the gates)."""
    best = run / "best_policy.zip"
    if best.exists():
        return best
    print(f"{run.name} kept no policy (no evaluation passed): its last checkpoint goes on")
    return run / "checkpoint.zip"


def check(policy: Path, config_file: Path) -> tuple[float, bool, list[list[float]]]:
    """The nominal rollout's distance and gates, and the lateral divergence of each draw of each
    seed set (``zoo_robustness.py``'s rollouts)."""
    config = replace(
        ExperimentConfig.load(config_file, ROBOT).env,
        randomisation=RandomisationConfig(),
        physics_dt=0.0,  # the description's step, whatever step training used
    )
    drawn = replace(
        config, randomisation=RandomisationConfig(start_yaw=True, friction_range=(0.8, 1.2))
    )
    model = PPO.load(policy, device="cpu")
    nominal = deterministic_report(model, ROBOT, config, 0)
    lateral = [
        [deterministic_report(model, ROBOT, drawn, s).lateral_divergence for s in range(f, f + 5)]
        for f in SEED_SETS
    ]
    return nominal.distance, nominal.passes, lateral


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="a new folder for the runs")
    parser.add_argument("--n-envs", type=int, default=64)
    parser.add_argument("--n-steps", type=int, default=64)
    parser.add_argument("--batch-size", type=int, default=1024)
    parser.add_argument(
        "--budgets", type=int, nargs=3, default=[1_400_000, 1_300_000, 1_500_000], metavar="N"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.out.exists():
        parser.error(f"--out {args.out} exists: give a new folder")
    args.out.mkdir(parents=True)
    rows, init, total = [], None, 0.0
    for k, (name, budget) in enumerate(zip(STAGES, args.budgets, strict=True), start=1):
        config_file = args.out / f"stage{k}.toml"
        config_file.write_text(stage_config(name, args, budget, init).to_toml())
        run = args.out / f"stage{k}"
        command = [sys.executable, "-m", "studio", "train", "--robot", ROBOT]
        command += ["--config", str(config_file), "--seed", str(args.seed), "--out", str(run)]
        print(f"stage {k} ({name}, {budget:,} steps): {' '.join(command[1:])}", flush=True)
        start = time.perf_counter()
        done = subprocess.run(command, check=False)  # its progress bar shows as it trains
        wall = time.perf_counter() - start
        if done.returncode != 0:
            print(f"stage {k} failed (exit {done.returncode}): see its output above and {run}")
            return 1
        total += wall
        rows.append((k, name, budget, wall))
        # Stage 2 starts from stage 1's last weights (the zoo's stage1.zip was its checkpoint),
        # stage 3 from stage 2's kept policy.
        init = kept(run) if k > 1 else run / "checkpoint.zip"
    distance, passes, lateral = check(kept(args.out / "stage3"), config_file)
    within = [sum(d <= BAR_LATERAL for d in draws) for draws in lateral]
    met = distance >= BAR_DISTANCE and passes and within[0] >= BAR_WITHIN
    lines = [
        f"# {platform.machine()} {available_cores()} cores, Python {platform.python_version()}, "
        f"{args.n_envs} copies × {args.n_steps} steps an update, minibatch {args.batch_size}, "
        f"seed {args.seed}",
        "",
        "| stage | config | steps | wall, min |",
        "|---|---|---|---|",
        *(f"| {k} | {name} | {budget:,} | {wall / 60:.1f} |" for k, name, budget, wall in rows),
        f"| all | | {sum(args.budgets):,} | **{total / 60:.1f}** |",
        "",
        "| kept policy | value | bar |",
        "|---|---|---|",
        f"| nominal distance in 600 steps | {distance:.2f} m | ≥ {BAR_DISTANCE:g} m |",
        f"| sidewinding gates | {'pass' if passes else 'fail'} | pass |",
        *(
            f"| lateral divergence, seeds {f}–{f + 4} | "
            f"{' '.join(f'{d:.2f}' for d in draws)} m ({n} of 5 ≤ {BAR_LATERAL} m) | "
            + (f"≥ {BAR_WITHIN} of 5" if f == SEED_SETS[0] else "(held out)")
            + " |"
            for f, draws, n in zip(SEED_SETS, lateral, within, strict=True)
        ),
        "",
        f"bar {'met' if met else 'missed'} in {total / 60:.1f} min (target ≤ 30 min)",
    ]
    text = "\n".join(lines)
    (args.out / "recipe.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
