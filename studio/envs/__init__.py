"""Gymnasium environments; importing this package registers them.

``snakegait/LineFollow-eels-v0`` and ``snakegait/LineFollow-seels-v0``: the line-following task
(:mod:`studio.envs.line_follow`) for the bundled robots; ``gymnasium.make(id, config=...)``
overrides the task settings.
"""

from __future__ import annotations

from studio.envs.config import LineFollowConfig
from studio.envs.line_follow import LineFollowEnv
from studio.extras import require

gym = require("gymnasium")

ENV_IDS = {"eels": "snakegait/LineFollow-eels-v0", "seels": "snakegait/LineFollow-seels-v0"}

for _robot, _env_id in ENV_IDS.items():
    if _env_id not in gym.registry:
        gym.register(
            id=_env_id,
            entry_point="studio.envs.line_follow:LineFollowEnv",
            kwargs={"robot": _robot},
            disable_env_checker=True,  # checked by the tests; it costs per step otherwise
        )

__all__ = ["ENV_IDS", "LineFollowConfig", "LineFollowEnv"]
