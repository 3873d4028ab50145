"""``snakegait-studio rollout``: a trained policy's deterministic rollout and its metrics."""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import replace
from pathlib import Path

from studio.envs import LineFollowConfig, LineFollowEnv
from studio.extras import require
from studio.rollout import record_rollout, rollout_report, save_rollout
from studio.warmstart import open_loop_policy


def _env_config(policy: Path, explicit: Path | None) -> LineFollowConfig:
    if explicit is not None:
        return LineFollowConfig.from_toml(explicit)
    beside = policy.parent / "config.toml"
    return LineFollowConfig.from_toml(beside) if beside.exists() else LineFollowConfig()


OPENLOOP = "openloop"  # the policy argument that names the hand-made gait


def openloop_config() -> LineFollowConfig:
    """The env the hand-made gait is recorded in: set-points swept linearly across each policy
    step, and a 50 m corridor — the gait does not steer, and the fitter wants all 30 s of it."""
    return replace(LineFollowConfig(), setpoint_hold="linear", corridor=50.0)


def main_rollout(args: argparse.Namespace) -> int:
    if str(args.policy) == OPENLOOP:
        config = LineFollowConfig.from_toml(args.config) if args.config else openloop_config()
        env = LineFollowEnv(args.robot, config)
        act, policy_hash = open_loop_policy(env), None
    else:
        sb3 = require("stable_baselines3")
        if not args.policy.exists():
            raise FileNotFoundError(f"{args.policy}: no such policy file")
        config = _env_config(args.policy, args.config)
        env = LineFollowEnv(args.robot, config)
        model = sb3.PPO.load(args.policy, device="cpu")
        policy_hash = "sha256:" + hashlib.sha256(args.policy.read_bytes()).hexdigest()

        def act(obs: object) -> object:
            return model.predict(obs, deterministic=True)[0]

    rollout = record_rollout(env, act, seed=args.seed, steps=args.steps, policy_hash=policy_hash)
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
