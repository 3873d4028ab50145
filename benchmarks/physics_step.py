"""The training physics step against the truth (the robot description's 2 ms), side by side.

    .venv/bin/python benchmarks/physics_step.py [--steps 600] [--policy PATH ...]

For each physics step (2, 5, 10 ms) and each regression gait — the hand-made gaits of every
bundled robot, and each ``--policy`` given (a policy is re-run at every step, so a policy
trained at 5 ms is also checked at 2 ms) — one 600-step rollout of the line-following env
(linear hold): distance along the line, its ratio to 2 ms, and env steps per second of the
rollout (policy inference included).  The check a training step must pass: every gait within
5 % of its 2 ms distance.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from studio.extras import require
from studio.learn.policy import env_config
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.rollout import record_rollout
from studio.task.scripted import handmade_policy

STEPS_S = (0.002, 0.005, 0.010)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--policy", type=Path, action="append", default=[])
    parser.add_argument("--robot", default="eels", help="robot of the --policy runs")
    args = parser.parse_args()
    # No corridor and no goal: the distance of the whole 600 steps, not of a cut-short episode.
    base = LineFollowConfig(
        setpoint_hold="linear", max_steps=args.steps, goal_distance=1000.0, corridor=1000.0
    )
    cases: list[tuple[str, str, Path | None]] = [
        ("eels", "hand-made", None),
        ("seels", "hand-made", None),
    ]
    cases += [(args.robot, str(p), p) for p in args.policy]
    print(f"{args.steps} env steps (50 ms each) per rollout; distance along the line, m")
    heads = "  ".join(f"{dt * 1000:>4.0f} ms (ratio, steps/s)" for dt in STEPS_S)
    print(f"{'robot':<6} {'gait':<36} {heads}")
    worst = 0.0
    PPO = require("stable_baselines3").PPO
    models: dict[object, object] = {}
    for robot, name, policy in cases:
        cells, reference = [], None
        for dt in STEPS_S:
            config = replace(base, physics_dt=dt)
            if policy is None:
                env = LineFollowEnv(robot, config)
                act = handmade_policy(env)
            else:
                settings = replace(env_config(policy, None), physics_dt=dt, max_steps=args.steps)
                env = LineFollowEnv(robot, settings)
                model = models.setdefault(policy, PPO.load(policy, device="cpu"))

                def act(obs, model=model):  # type: ignore[no-untyped-def]
                    return model.predict(obs, deterministic=True)[0]

            start = time.perf_counter()
            rollout = record_rollout(env, act, seed=0)
            rate = rollout.steps / (time.perf_counter() - start)
            distance = float(rollout.distance[-1])
            reference = reference if reference is not None else distance
            ratio = distance / reference if reference else float("nan")
            worst = max(worst, abs(ratio - 1.0))
            cells.append(f"{distance:7.2f} ({ratio:5.3f}, {rate:6.0f})")
        print(f"{robot:<6} {name[-36:]:<36} " + "  ".join(cells), flush=True)
    print(f"largest change from 2 ms: {worst * 100:.1f} % (the check: ≤ 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
