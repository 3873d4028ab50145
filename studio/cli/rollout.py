"""``snakegait-studio rollout``: a trained policy's deterministic rollout and its metrics."""

from __future__ import annotations

import json
from pathlib import Path

from studio.learn.policy import policy_in_env
from studio.task.rollout import record_rollout, rollout_report, save_rollout


def main_rollout(
    robot: str, policy: str | Path, out: Path, config: Path | None, seed: int, steps: int
) -> int:
    """Record ``policy``'s rollout on ``robot`` into ``out`` and print its metrics (JSON)."""
    env, act, policy_hash = policy_in_env(robot, policy, config)
    rollout = record_rollout(env, act, seed=seed, steps=steps, policy_hash=policy_hash)
    digest = save_rollout(rollout, out)
    twist = [int(i) for i in env.robot.twist_mask().nonzero()[0]]
    report = rollout_report(rollout, twist)
    print(
        json.dumps(
            {
                "rollout": str(out),
                "rollout_hash": digest,
                "end": rollout.meta["end"],
                **report.as_dict(),
                "failures": report.failures,
            },
            indent=2,
        )
    )
    return 0
