"""``snakegait-studio rollout``: a trained policy's deterministic rollout and its metrics."""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from studio.envs import LineFollowConfig, LineFollowEnv
from studio.extras import require
from studio.rollout import record_rollout, rollout_report, save_rollout


def _env_config(policy: Path, explicit: Path | None) -> LineFollowConfig:
    if explicit is not None:
        return LineFollowConfig.from_toml(explicit)
    beside = policy.parent / "config.toml"
    return LineFollowConfig.from_toml(beside) if beside.exists() else LineFollowConfig()


def main_rollout(args: argparse.Namespace) -> int:
    sb3 = require("stable_baselines3")
    if not args.policy.exists():
        raise FileNotFoundError(f"{args.policy}: no such policy file")
    config = _env_config(args.policy, args.config)
    env = LineFollowEnv(args.robot, config)
    model = sb3.PPO.load(args.policy, device="cpu")
    policy_hash = "sha256:" + hashlib.sha256(args.policy.read_bytes()).hexdigest()
    rollout = record_rollout(
        env,
        lambda obs: model.predict(obs, deterministic=True)[0],
        seed=args.seed,
        steps=args.steps,
        policy_hash=policy_hash,
    )
    digest = save_rollout(rollout, args.out)
    twist = [i for i, j in enumerate(env.robot.joints) if j.kind == "twist"]
    report = rollout_report(rollout, twist)
    print(
        json.dumps(
            {
                "rollout": str(args.out),
                "rollout_hash": digest,
                "end": rollout.meta["end"],
                **report.as_dict(),
                "failures": report.failures,
            },
            indent=2,
        )
    )
    return 0
