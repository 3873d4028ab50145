"""Every committed zoo policy rolls out to the metrics recorded beside it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stable_baselines3 import PPO

from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.rollout import record_rollout, rollout_report

ZOO = Path(__file__).resolve().parents[2] / "studio" / "zoo"
ENTRIES = sorted(p for p in ZOO.glob("*") if (p / "policy.zip").exists()) if ZOO.exists() else []


@pytest.mark.slow
@pytest.mark.parametrize("entry", ENTRIES, ids=lambda p: p.name)
def test_zoo_policy_reproduces_its_metrics(entry: Path) -> None:
    recorded = json.loads((entry / "metrics.json").read_text())
    robot = recorded["robot"]
    # On the robot description's model, whatever step and draws training used.
    config = LineFollowConfig.from_toml(entry / "config.toml").nominal()
    env = LineFollowEnv(robot, config)
    model = PPO.load(entry / "policy.zip", device="cpu")
    rollout = record_rollout(env, lambda obs: model.predict(obs, deterministic=True)[0], seed=0)
    twist = [i for i, j in enumerate(env.robot.joints) if j.kind == "twist"]
    report = rollout_report(rollout, twist)
    assert report.passes == recorded["passes"]
    assert report.counting_speed == pytest.approx(recorded["counting_speed"], abs=0.02)
    assert report.lateral_divergence == pytest.approx(recorded["lateral_divergence"], abs=0.1)
    assert report.max_link_height == pytest.approx(recorded["max_link_height"], abs=0.03)
