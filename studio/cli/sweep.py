"""``snakegait-studio sweep``: seeds × a grid of settings on Ray Tune (studio.learn.sweep)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from studio.cli.args import add_robot
from studio.learn.config import ExperimentConfig, config_path
from studio.learn.sweep import parse_grid, parse_seeds, sweep, with_settings
from studio.view.curves import plot_learning_curve

EPILOG = """\
examples:
  snakegait-studio sweep smooth-robust --robot eels --seeds 0-3 --out sweeps/eels
  snakegait-studio sweep default --robot seels --seeds 0-19 \\
      --grid ppo.learning_rate=1e-4,3e-5 --grid env.reward.c1_safety=0.5,1.0 --out sweeps/grid
  snakegait-studio sweep default --robot seels --seeds 0-19 --address HEAD:6379 --out /shared/s

Each trial is a training run in OUT/runs/<trial>/ (config, checkpoints, learning curve, best
policy), resumable with `train --resume`; OUT/sweep.md tables every trial and the best policy
per seed.  Run the same command again to carry on an interrupted sweep.  Ray comes with the
cluster extra: pip install 'snakegait[cluster]'.  docs/cluster.md: running on several machines.
"""


def add_sweep_command(commands: Any) -> None:
    sweep_parser = commands.add_parser(
        "sweep",
        help="train many seeds (and a grid of settings) at once on Ray Tune",
        description=(
            "Train CONFIG (an experiment of studio/configs by name, or a .toml path) for every "
            "seed and every combination of the --grid values, one trial per run, on Ray Tune: "
            "a Ray started here for the sweep, or a cluster's with --address."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sweep_parser.add_argument(
        "config", help="experiment name (default, smooth-robust, ...) or .toml"
    )
    add_robot(sweep_parser)
    sweep_parser.add_argument(
        "--seeds", required=True, help="seeds: N, N-M or a comma list (e.g. 0-19 or 0,3,7-9)"
    )
    sweep_parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="TABLE.KEY=V1,V2",
        help="a setting to sweep, its values comma-separated (repeatable; e.g. "
        "ppo.learning_rate=1e-4,3e-5); every combination runs for every seed",
    )
    sweep_parser.add_argument(
        "--address",
        help="a running Ray cluster's head (HOST:6379, or ray://HOST:10001); default: a Ray "
        "started on this machine for the sweep",
    )
    sweep_parser.add_argument(
        "--cpus-per-trial",
        type=float,
        default=2.0,
        help="CPUs Ray reserves per trial (default 2: a run's blocks of envs use two cores)",
    )
    sweep_parser.add_argument(
        "--total-timesteps", type=int, help="override every trial's budget ([train])"
    )
    sweep_parser.add_argument("--out", type=Path, required=True, help="the sweep's folder")


def main_sweep(args: argparse.Namespace) -> int:
    config = ExperimentConfig.load(config_path(args.config), args.robot)
    if args.total_timesteps is not None:
        config = with_settings(config, {"train.total_timesteps": args.total_timesteps})
    grid = parse_grid(args.grid)
    seeds = parse_seeds(args.seeds)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    trials = sweep(
        config,
        args.robot,
        args.out,
        seeds,
        grid,
        address=args.address,
        cpus_per_trial=args.cpus_per_trial,
        progress=lambda line: print(f"sweep: {line}", file=sys.stderr),
    )
    for trial in trials:  # the learning curves, drawn once the trials are done
        if (trial.folder / "learning_curve.csv").exists():
            plot_learning_curve(
                trial.folder / "learning_curve.csv", trial.folder / "learning_curve.png"
            )
    print((args.out / "sweep.md").read_text(), end="")
    kept = sum(t.best is not None for t in trials)
    print(f"\n{len(trials)} trials, {kept} kept a policy; {args.out / 'sweep.json'}")
    return 0
