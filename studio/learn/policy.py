"""A policy as a function of its env: a trained PPO ``.zip``, or the hand-made gait.

Used by ``rollout``, the demo and the report; PPO (stable-baselines3, torch) is imported only
for a ``.zip``, so the hand-made gait runs without the learning libraries.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from shared.robot import RobotDescription
from studio.extras import require
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.rollout import Policy, file_hash
from studio.task.scripted import handmade_policy

HANDMADE = "handmade"  # the policy argument that names the hand-made gait
# The name it had until 2026-12-21 (run folders' command.txt and older notes say `rollout
# openloop`), still understood: every certified gait runs open loop, so it named nothing.
LEGACY_HANDMADE = "openloop"


def names_handmade(policy: str | Path) -> bool:
    """Whether a policy argument names the hand-made gait (:data:`HANDMADE`, or its old name)."""
    return str(policy) in (HANDMADE, LEGACY_HANDMADE)


def env_config(policy: Path, explicit: Path | None) -> LineFollowConfig:
    """The env a policy ran in: ``explicit`` as given, at the robot description's own physics
    step (a coarser training step is for training only); else its run's ``config.toml`` on the
    description's model (:meth:`LineFollowConfig.nominal`: a run trained under friction and
    start-yaw draws is rolled out, and so distilled, on the model certification replays)."""
    if explicit is not None:
        return replace(LineFollowConfig.from_toml(explicit), physics_dt=0.0)
    beside = policy.parent / "config.toml"
    return (LineFollowConfig.from_toml(beside) if beside.exists() else LineFollowConfig()).nominal()


def handmade_config() -> LineFollowConfig:
    """The env the hand-made gait is recorded in: set-points swept linearly across each policy
    step, and a 50 m corridor — the gait does not steer, and the fitter wants all 30 s of it."""
    return replace(LineFollowConfig(), setpoint_hold="linear", corridor=50.0)


def policy_in_env(
    robot: str | RobotDescription, policy: str | Path, config: Path | None = None
) -> tuple[LineFollowEnv, Policy, str | None]:
    """The env a policy runs in, the policy as a function, and its hash (None: hand-made).

    ``policy`` is a PPO ``.zip`` (env settings: ``config``, else the run's ``config.toml``
    beside it) or :data:`HANDMADE` (env: ``config``, else :func:`handmade_config`).  Raises
    FileNotFoundError for a missing policy file."""
    if names_handmade(policy):
        settings = LineFollowConfig.from_toml(config) if config else handmade_config()
        env = LineFollowEnv(robot, settings)
        return env, handmade_policy(env), None
    path = Path(policy)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such policy file")
    env = LineFollowEnv(robot, env_config(path, config))
    model = require("stable_baselines3").PPO.load(path, device="cpu")

    def act(obs: npt.NDArray[np.float32]) -> npt.ArrayLike:
        action: npt.ArrayLike = model.predict(obs, deterministic=True)[0]
        return action

    return env, act, file_hash(path)
