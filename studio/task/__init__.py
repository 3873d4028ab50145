"""The task: the paper's line-following environment and what runs in it.

Above :mod:`studio.sim`, below the gaits and learning layers:

* :mod:`studio.task.config` and :mod:`studio.task.line_follow` — the task settings (one typed
  table) and the gymnasium environment (observation, action modes, reward, termination);
* :mod:`studio.task.handmade` — the hand-made sidewinders: the task's reference motion (the
  residual action mode's base, the warm start's demonstrations, the model's sanity checks) and
  the baselines; :mod:`studio.task.scripted` runs one as the env's scripted policy;
* :mod:`studio.task.rollout` — a recorded episode (the file fitting reads) and
  :mod:`studio.task.metrics`, the sidewinding gates.

Importing this package registers the environments with gymnasium:
``snakegait/LineFollow-eels-v0`` and ``snakegait/LineFollow-seels-v0``: the line-following task
(:mod:`studio.task.line_follow`) for the bundled robots; ``gymnasium.make(id, config=...)``
overrides the task settings.
"""

from __future__ import annotations

import gymnasium as gym

from studio.task.config import (
    LineFollowConfig,
    ObservationConfig,
    RandomisationConfig,
    RewardConfig,
    ShapingConfig,
)
from studio.task.line_follow import LineFollowEnv

ENV_IDS = {"eels": "snakegait/LineFollow-eels-v0", "seels": "snakegait/LineFollow-seels-v0"}

for _robot, _env_id in ENV_IDS.items():
    if _env_id not in gym.registry:
        gym.register(
            id=_env_id,
            entry_point="studio.task.line_follow:LineFollowEnv",
            kwargs={"robot": _robot},
            disable_env_checker=True,  # checked by the tests; it costs per step otherwise
        )

__all__ = [
    "ENV_IDS",
    "LineFollowConfig",
    "LineFollowEnv",
    "ObservationConfig",
    "RandomisationConfig",
    "RewardConfig",
    "ShapingConfig",
]
