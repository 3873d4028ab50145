#!/usr/bin/env python3
"""Line-following env speed against raw ``mj_step`` for the same physics (issue target ≥ 0.8).

For each robot: run the env with uniform random actions (fixed seed) for N steps, recording the
actuator controls it applied in every command cycle; then replay exactly those controls with raw
``mujoco.mj_step`` (same model, same substeps) and time that.  The ratio is env steps/s divided
by raw env-step-equivalents/s.  One process, one thread.

    .venv/bin/python benchmarks/env_speed.py [--steps 3000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np

from studio.task import LineFollowConfig, LineFollowEnv


def measure(robot: str, steps: int, seed: int) -> tuple[float, float, int]:
    env = LineFollowEnv(robot, LineFollowConfig())
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, robot_joints(env)))
    physics = env.physics
    resets = 0
    # Timed run (no recording), then an identical recorded run for the raw replay.
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=seed)
            resets += 1
    env_time = time.perf_counter() - start

    env.reset(seed=seed)
    controls: list[np.ndarray] = []
    physics.setpoint_trace = controls
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=seed)
    physics.setpoint_trace = None

    model = physics.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    substeps = physics.substeps_per_command
    start = time.perf_counter()
    for ctrl in controls:
        data.ctrl[physics._actuator_index] = ctrl
        mujoco.mj_step(model, data, nstep=substeps)
    raw_time = time.perf_counter() - start
    return steps / env_time, steps / raw_time, resets


def robot_joints(env: LineFollowEnv) -> int:
    return env.robot.n_joints


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, python "
        f"{platform.python_version()}, mujoco {mujoco.__version__}; {args.steps} steps, "
        f"median of {args.repeats} seeds"
    )
    print(f"{'robot':<6} {'env steps/s':>12} {'raw steps/s':>12} {'ratio':>6} {'sim s/wall s':>13}")
    for robot in ("eels", "seels"):
        runs = sorted(
            (measure(robot, args.steps, seed) for seed in range(args.repeats)),
            key=lambda r: r[0] / r[1],
        )
        env_rate, raw_rate, _ = runs[len(runs) // 2]  # the median run by ratio
        print(
            f"{robot:<6} {env_rate:>12.0f} {raw_rate:>12.0f} {env_rate / raw_rate:>6.2f} "
            f"{env_rate * LineFollowConfig().policy_dt:>13.1f}"
        )


if __name__ == "__main__":
    main()
