#!/usr/bin/env python3
"""How close PPO's training runs to the physics limit (issue: collection ≥ 0.8 of it, end to end
≥ 0.6), by robot and physics step, three figures in one run.

1. **The physics limit**: bare ``mj_step`` per second on all cores, the faster of two ways of
   stepping ``n_envs`` robots: one process per core, each stepping its share with one
   ``mj_step(nstep=…)`` call per robot and env step, all at once; and one ``mujoco.batch`` over
   all of them on every core, one native call per env step.  The robots walk the hand-made
   sidewinder (its set-points written once per env step), so the contacts and solver work are
   those of a moving snake; nothing else runs.  Divided by the physics steps in one env step, it
   is the env steps per second no training can beat on this machine.
2. **PPO**: the model built exactly as ``snakegait-studio train`` builds it from the config,
   one warm-up update, then ``learn`` timed over ``--steps`` env steps, split into collecting
   rollouts (env steps, guards, rewards, the policy's forward passes) and the gradient updates.
3. **The ratios**: collection's env steps/s over the limit, and end to end (updates included).
   The limit is measured both ways before and again after the PPO run, and the fastest of the
   four is the one divided by (this VM drifts within a row: a slow moment must not flatter).
4. **PPO's own physics** (``--vec-env batch`` only): the hand-made gait is not the motion PPO
   steps, and a step's cost depends on it (its contacts, the solver's work): a sample of the
   native calls PPO made (every :data:`SAMPLE_EVERY` th, each with the state it started from
   and its controls) is run again after the PPO run, each from its own state, back to back with
   nothing between: the same physics alone.  Collection over that rate is the share of
   collection that is physics of the training's own motion; the rest is the task, the policy and
   the calls' cold caches.

Every row runs in its own process (no row warms the next), the limit measured right before its
PPO run.  This VM's speed drifts (2× within minutes), so compare the ratios, each of which
shares one row's machine, and with ``--repeats`` alternate the vec envs row by row.

    .venv/bin/python benchmarks/physics_limit.py [--robot eels seels] [--physics-dt 0.005 0.002]
        [--config smooth-robust] [--vec-env batch] [--n-envs 64] [--steps 32768] [--seconds 3]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import mujoco
import numpy as np
from mujoco import batch as native
from train_speed import measure  # a benchmark beside this one

from shared.robot import load_robot
from studio.learn.config import ExperimentConfig, config_path
from studio.sim.batch import PhysicsBatch, available_cores
from studio.sim.physics import SnakePhysics
from studio.task.handmade import ramped_open_loop


def _walking(robot: str, count: int, physics_dt: float, steps_per_env_step: int) -> tuple:
    """``count`` robots a few steps into the hand-made gait, and their set-points: 30 s of it,
    ramped in, phase-shifted per robot so that they do not step in lock-step."""
    description = load_robot(robot)
    members = [SnakePhysics(description, timestep=physics_dt) for _ in range(count)]
    env_dt = steps_per_env_step * physics_dt
    times = env_dt * np.arange(int(30.0 / env_dt))
    tracks = [ramped_open_loop(description, times, 2.0, offset=0.37 * k) for k in range(count)]
    for physics in members:  # off the ground's first contact: into the gait
        mujoco.mj_step(physics.model, physics.data, nstep=20)
    return members, np.stack(tracks, axis=1)  # (row, robot, joint)


def _step_robots(
    robot: str,
    count: int,
    physics_dt: float,
    steps_per_env_step: int,
    seconds: float,
    ready: Any,
    results: Any,
) -> None:
    """In a worker process: ``count`` robots walking the hand-made gait, stepped bare for
    ``seconds`` once every worker is ready; puts the MuJoCo steps taken on ``results``."""
    members, tracks = _walking(robot, count, physics_dt, steps_per_env_step)
    actuators = members[0]._actuator_index
    ready.wait()
    done, row = 0, 0
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        setpoints = tracks[row % len(tracks)]
        for physics, setpoint in zip(members, setpoints, strict=True):
            physics.data.ctrl[actuators] = setpoint
            mujoco.mj_step(physics.model, physics.data, nstep=steps_per_env_step)
        done += count * steps_per_env_step
        row += 1
    results.put(done)


SAMPLE_EVERY = 5  # of PPO's native calls, the share kept to be run again alone


class RecordedBatch:
    """A ``mujoco.batch.Batch`` that keeps every :data:`SAMPLE_EVERY` th ``rollout`` call
    with its starting state and controls in ``calls`` (the rest of the batch passes through)."""

    def __init__(self, batch: native.Batch, calls: list) -> None:
        self._batch, self._calls, self._count = batch, calls, 0

    def rollout(self, nstep: int, control: np.ndarray, **kwargs: Any) -> Any:
        self._count += 1
        if self._count % SAMPLE_EVERY == 0:
            state = np.array(self._batch.state, copy=True)
            self._calls.append((self._batch, state, control.copy(), nstep))
        return self._batch.rollout(nstep, control, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._batch, name)


def recorded_calls_rate(calls: list) -> float:
    """MuJoCo steps per second of the recorded calls run again, each from its own state, back
    to back (the same physics as in training: a restored state steps to the same bits)."""
    steps, seconds = 0, 0.0
    for batch, state, control, nstep in calls:
        batch.state[:] = state
        start = time.perf_counter()
        batch.rollout(nstep, control, record=("qpos",))
        seconds += time.perf_counter() - start
        steps += nstep * len(state)
    return steps / seconds if seconds else float("nan")


def native_limit(
    robot: str, n_envs: int, physics_dt: float, steps_per_env_step: int, seconds: float
) -> float:
    """Bare MuJoCo steps per second of one ``mujoco.batch`` over ``n_envs`` robots on every
    core, one call per env step, the set-points written between the calls."""
    members, tracks = _walking(robot, n_envs, physics_dt, steps_per_env_step)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    batch = native.Batch(members[0].model, n_envs, nthread=available_cores())
    for i, physics in enumerate(members):
        row = np.empty(batch.nstate)
        mujoco.mj_getState(physics.model, physics.data, row, kind)
        batch.state[i] = row
    ctrl, actuators = batch.bind("ctrl"), members[0]._actuator_index
    done, row = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        ctrl[:, actuators] = tracks[row % len(tracks)]
        batch.step(nstep=steps_per_env_step)
        done += n_envs * steps_per_env_step
        row += 1
    return done / (time.perf_counter() - start)


def physics_limit(
    robot: str, n_envs: int, physics_dt: float, steps_per_env_step: int, seconds: float
) -> float:
    """Bare MuJoCo steps per second over all cores (one process each), ``n_envs`` robots in
    all."""
    cores = min(available_cores(), n_envs)
    shares = [round((k + 1) * n_envs / cores) - round(k * n_envs / cores) for k in range(cores)]
    context = mp.get_context("forkserver")
    ready, results = context.Barrier(cores), context.Queue()
    workers = [
        context.Process(  # type: ignore[attr-defined]
            target=_step_robots,
            args=(robot, share, physics_dt, steps_per_env_step, seconds, ready, results),
        )
        for share in shares
    ]
    for worker in workers:
        worker.start()
    steps = [results.get(timeout=600) for _ in workers]
    for worker in workers:
        worker.join()
    return sum(steps) / seconds


def row(args: argparse.Namespace) -> dict:
    """One robot and physics step, in this process."""
    config = ExperimentConfig.load(config_path(args.config), args.robot)
    dt = args.physics_dt[0]
    env = replace(config.env, physics_dt=dt)
    ppo = replace(config.ppo, n_envs=args.n_envs) if args.n_envs else config.ppo
    description = load_robot(args.robot)
    physics_dt = dt or description.physics.timestep
    steps_per_env_step = round(1.0 / (env.policy_rate_hz * physics_dt))
    bare = (args.robot, ppo.n_envs, physics_dt, steps_per_env_step, args.seconds)
    processes, batched = [physics_limit(*bare)], [native_limit(*bare)]
    calls: list = []
    built = PhysicsBatch.__init__

    def recording(self: PhysicsBatch, *args: Any, **kwargs: Any) -> None:
        built(self, *args, **kwargs)
        self._batch = RecordedBatch(self._native(), calls)  # type: ignore[assignment]

    PhysicsBatch.__init__ = recording  # type: ignore[method-assign]
    timed = measure(
        args.robot,
        replace(config, env=env, ppo=ppo),
        args.vec_env[0],
        args.blocks or available_cores(),
        args.steps,
        None,
    )
    # Measured again after PPO, the faster of the two kept: this VM's speed drifts within a
    # row, and a limit caught in a slow moment would flatter the ratios.
    PhysicsBatch.__init__ = built  # type: ignore[method-assign]
    own = recorded_calls_rate(calls) / steps_per_env_step
    calls.clear()
    processes.append(physics_limit(*bare))
    batched.append(native_limit(*bare))
    limit = max(*processes, *batched)
    limit_env = limit / steps_per_env_step
    collect_rate = timed["steps"] / (timed["wall_s"] * timed["collect_share"])
    return {
        "robot": args.robot,
        "physics_dt": physics_dt,
        "n_envs": ppo.n_envs,
        "vec_env": args.vec_env[0],
        "mj_steps_per_s": limit,
        "processes_mj_steps_per_s": max(processes),
        "native_mj_steps_per_s": max(batched),
        "limit_env_steps_per_s": limit_env,
        "collect_env_steps_per_s": collect_rate,
        "collect_ratio": collect_rate / limit_env,
        "end_to_end_env_steps_per_s": timed["steps_per_s"],
        "end_to_end_ratio": timed["steps_per_s"] / limit_env,
        "own_env_steps_per_s": own,
        "own_collect_ratio": collect_rate / own,
        "own_end_to_end_ratio": timed["steps_per_s"] / own,
    }


def _figure(value: float, spec: str) -> str:
    """``value`` as ``spec``, or — where there is none (PPO's calls are recorded with
    ``batch`` only)."""
    return "—" if math.isnan(value) else format(value, spec)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", nargs="+", default=["eels", "seels"], dest="robots")
    parser.add_argument(
        "--physics-dt", type=float, nargs="+", default=[0.005, 0.002], help="s; 0: the robot's"
    )
    parser.add_argument("--config", default="smooth-robust", help="a committed name or a path")
    parser.add_argument("--vec-env", nargs="+", default=["batch"])
    parser.add_argument("--blocks", type=int, default=0, help="blocks (processes); 0: one a core")
    parser.add_argument("--n-envs", type=int, default=0, help="copies; 0: the config's")
    parser.add_argument("--steps", type=int, default=20480, help="timed PPO env steps a row")
    parser.add_argument("--seconds", type=float, default=3.0, help="bare physics, s a row")
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="rounds: each runs every vec env once, in turn (this VM's speed drifts; compare "
        "rows of one round)",
    )
    parser.add_argument("--row", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        args.robot = args.robots[0]
        print(json.dumps(row(args)))
        return 0
    print(
        f"# {platform.machine()} {available_cores()} cores, Python {platform.python_version()}, "
        f"config {args.config}, {args.steps} timed PPO steps a row"
    )
    print(
        "| robot | physics step | vec env | copies | bare mj_step/s: processes | native batch "
        "| limit, env steps/s "
        "| collecting, env steps/s | collecting / limit | end to end, env steps/s "
        "| end to end / limit | PPO's own calls alone, env steps/s | collecting / that "
        "| end to end / that |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        for dt in args.physics_dt:
            for vec_env in [v for _ in range(args.repeats) for v in args.vec_env]:
                command = [sys.executable, __file__, "--row", "--robot", robot]
                command += ["--physics-dt", str(dt), "--config", args.config]
                command += ["--vec-env", vec_env, "--blocks", str(args.blocks)]
                command += ["--n-envs", str(args.n_envs), "--steps", str(args.steps)]
                command += ["--seconds", str(args.seconds)]
                done = subprocess.run(command, capture_output=True, text=True, check=False)
                if done.returncode != 0:
                    last = (done.stderr.strip().splitlines() or ["no output"])[-1]
                    print(f"| {robot} | {dt} | {vec_env} | failed: {last} |||||||||||", flush=True)
                    continue
                r = json.loads(done.stdout.strip().splitlines()[-1])
                print(
                    f"| {robot} | {r['physics_dt'] * 1000:g} ms | {vec_env} | {r['n_envs']} "
                    f"| {r['processes_mj_steps_per_s']:,.0f} | {r['native_mj_steps_per_s']:,.0f} "
                    f"| {r['limit_env_steps_per_s']:,.0f} "
                    f"| {r['collect_env_steps_per_s']:,.0f} | {r['collect_ratio']:.2f} "
                    f"| {r['end_to_end_env_steps_per_s']:,.0f} | {r['end_to_end_ratio']:.2f} "
                    f"| {_figure(r['own_env_steps_per_s'], ',.0f')} "
                    f"| {_figure(r['own_collect_ratio'], '.2f')} "
                    f"| {_figure(r['own_end_to_end_ratio'], '.2f')} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
