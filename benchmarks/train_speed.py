#!/usr/bin/env python3
"""PPO training throughput (issue target: ≥ 3,000 env steps/s on 2 cores), by vectorised env.

For each ``vec_env`` asked for, in its own process (so no run warms the next one): build the PPO
model exactly as ``snakegait-studio train`` does from a committed config, run one short
``learn`` to warm up (imports, first allocations, process start-up), then time ``learn`` over
``--steps`` env steps and split the time into collecting rollouts (env steps plus the policy's
forward passes) and PPO's gradient updates.  No evaluation rollouts and no checkpoints are in
the timed part; a real run adds one deterministic 600-step evaluation every ``eval_every`` steps
(about 1 % at the committed 50,000).

    .venv/bin/python benchmarks/train_speed.py [--config studio/configs/residual.toml]
        [--robot eels] [--steps 40960] [--vec-env blocks subproc dummy] [--blocks 2]
        [--physics-dt 0 0.005]

``--physics-dt`` gives a row per vec env and training physics step (s; 0: the description's),
overriding the config's ``[env] physics_dt``, so two steps are timed side by side in one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from studio.learn.config import ExperimentConfig  # after the thread setting
from studio.learn.train import new_model


def measure(
    robot: str,
    config: str | ExperimentConfig,
    vec_env: str,
    blocks: int,
    steps: int,
    physics_dt: float | None,
) -> dict:
    """One row, in this process (``config``: a path, or the config itself)."""
    if not isinstance(config, ExperimentConfig):
        config = ExperimentConfig.load(config, robot)
    config = replace(config, train=replace(config.train, vec_env=vec_env, vec_blocks=blocks))
    if physics_dt is not None:
        config = replace(config, env=replace(config.env, physics_dt=physics_dt))
    model = new_model(robot, config, seed=0)
    update = {"s": 0.0}
    original = model.train

    def timed_train() -> None:
        start = time.perf_counter()
        original()
        update["s"] += time.perf_counter() - start

    model.train = timed_train
    per_update = config.ppo.n_envs * config.ppo.n_steps
    model.learn(per_update)  # warm-up
    update["s"] = 0.0
    rounded = max(per_update, steps // per_update * per_update)
    start = time.perf_counter()
    model.learn(rounded, reset_num_timesteps=False)
    wall = time.perf_counter() - start
    model.get_env().close()
    return {
        "vec_env": vec_env,
        "physics_dt": config.env.physics_dt,
        "blocks": blocks if vec_env in ("blocks", "batch") else None,
        "steps": rounded,
        "wall_s": wall,
        "steps_per_s": rounded / wall,
        "collect_share": 1.0 - update["s"] / wall,
        "update_share": update["s"] / wall,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="studio/configs/residual.toml")
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--steps", type=int, default=40960, help="timed env steps per row")
    parser.add_argument(
        "--vec-env", nargs="+", default=["blocks", "subproc", "dummy"], dest="vec_envs"
    )
    parser.add_argument("--blocks", type=int, default=2, help="blocks (processes) for 'blocks'")
    parser.add_argument(
        "--physics-dt", type=float, nargs="+", default=[None], help="s; 0: the description's"
    )
    parser.add_argument("--row", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        dt = args.physics_dt[0]
        result = measure(args.robot, args.config, args.vec_envs[0], args.blocks, args.steps, dt)
        print(json.dumps(result))
        return 0

    print(
        f"# {platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"config {Path(args.config).name}, robot {args.robot}, {args.steps} timed steps a row"
    )
    print("| vec env | training physics step | env steps/s | collecting | PPO updates | wall, s |")
    print("|---|---|---|---|---|---|")
    for vec_env in args.vec_envs:
        for dt in args.physics_dt:
            command = [sys.executable, __file__, "--row", "--config", args.config]
            command += ["--robot", args.robot, "--steps", str(args.steps)]
            command += ["--vec-env", vec_env, "--blocks", str(args.blocks)]
            if dt is not None:
                command += ["--physics-dt", str(dt)]
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                print(f"| {vec_env} | {dt} | failed: {done.stderr.strip().splitlines()[-1]} |||")
                continue
            row = json.loads(done.stdout.strip().splitlines()[-1])
            label = f"{vec_env} ×{row['blocks']}" if row["blocks"] else vec_env
            step = f"{row['physics_dt'] * 1000:g} ms" if row["physics_dt"] else "description's"
            print(
                f"| {label} | {step} | {row['steps_per_s']:,.0f} | {row['collect_share']:.0%} "
                f"| {row['update_share']:.0%} | {row['wall_s']:.1f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
