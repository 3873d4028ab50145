"""A training experiment's configuration: the ``[env]``, ``[ppo]`` and ``[train]`` tables of a
``studio/configs/NAME.toml`` (or any .toml path), resolved for a robot, read and written back
(``config.toml`` in a run's folder).  ``studio.learn.train`` runs what it describes."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

from studio.artefacts import CONFIG_DIR, package_path
from studio.errors import ConfigError
from studio.gaits.pipeline import DEFAULT_K
from studio.task import LineFollowConfig
from studio.task.config import SCRIPTED_RAMP, check_choices, read_config

# ``warm_start``'s value for the hand-made gait until 2026-12-21, read as "handmade" (the zoo's
# first-stage runs were made with it).
LEGACY_WARM_START = "openloop"


@dataclass(frozen=True)
class PPOConfig:
    n_envs: int = 8
    n_steps: int = 256  # per env, per update
    batch_size: int = 512
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (128, 128)


@dataclass(frozen=True)
class TrainConfig:
    total_timesteps: int = 2_000_000
    # "batch" (every copy in this process, stepped as one numpy batch with the physics of all
    # of them in one native call on every core: studio.task.batch), "blocks" (the copies cut
    # into vec_blocks blocks, one in this process and the others in worker processes, each copy
    # stepped on its own: studio.learn.vecenv), "subproc" (one process per copy) or "dummy" (one
    # after the other in this process).  All give the same numbers; they differ in speed
    # (benchmarks/physics_limit.py: "batch" gains with many copies).
    vec_env: Literal["batch", "blocks", "subproc", "dummy"] = "blocks"
    vec_blocks: int = 2
    torch_threads: int = 1
    eval_every: int = 50_000  # timesteps
    checkpoint_minutes: float = 5.0
    eval_seed: int = 0
    # Opt-in curriculum (studio.learn.warmstart): "handmade" clones the hand-made gait before PPO,
    # "gait" the gait file warm_start_gait (relative to the folder holding the studio package).
    warm_start: Literal["none", "handmade", "gait"] = "none"
    warm_start_gait: str = ""
    warm_start_episodes: int = 16
    warm_start_noise: float = 0.1  # std of the noise on executed demonstration actions
    warm_start_epochs: int = 30
    warm_start_corridor: float = 50.0  # m: demonstrations are not cut short by the corridor
    warm_start_ramp: float = SCRIPTED_RAMP  # s: demonstrations blend onto the gait from rest
    # Fine-tuning stage: a policy .zip whose parameters PPO starts from ("" = a random network).
    init_policy: str = ""
    # m/s: passing evaluations this close to the fastest one tie; the straighter wins the tie.
    speed_tie: float = 0.0
    # "speed": keep the fastest passing evaluation (speed_tie above); "distilled": keep the
    # one whose certified distilled gait does best (studio.learn.evaluation): every evaluation then
    # distils its rollout (fourier, distil_k harmonics), certifies and replays it; "policy": the
    # same evaluations, keeping the policy whose worst rollout over the draws does best.
    select_on: Literal["speed", "distilled", "policy"] = "speed"
    distil_k: int = DEFAULT_K
    eval_draws: int = 0  # extra rollouts with friction and start yaw drawn ("distilled", "policy")

    def __post_init__(self) -> None:
        check_choices(self)
        if (self.warm_start == "gait") != bool(self.warm_start_gait):
            raise ConfigError("warm_start = 'gait' and warm_start_gait go together")
        if self.vec_blocks < 1:
            raise ConfigError(f"vec_blocks must be at least 1, got {self.vec_blocks!r}")
        if self.init_policy and self.warm_start != "none":
            raise ConfigError("init_policy and warm_start both set: a run starts from one of them")
        if self.distil_k < 1 or self.eval_draws < 0:
            raise ConfigError("distil_k must be ≥ 1 and eval_draws ≥ 0")
        if not self.speed_tie >= 0.0:
            raise ConfigError(f"speed_tie must be >= 0 m/s, got {self.speed_tie!r}")

    def init_policy_path(self) -> Path | None:
        """``init_policy`` resolved (``studio.artefacts.package_path``), or None when unset."""
        return _project_path(self.init_policy)

    def warm_start_gait_path(self) -> Path | None:
        """``warm_start_gait`` resolved (``studio.artefacts.package_path``), or None when unset."""
        return _project_path(self.warm_start_gait)


def _project_path(text: str) -> Path | None:
    if not text:
        return None
    return package_path(text)


@dataclass(frozen=True)
class ExperimentConfig:
    env: LineFollowConfig
    ppo: PPOConfig
    train: TrainConfig

    @classmethod
    def load(cls, path: str | Path, robot: str | None = None) -> ExperimentConfig:
        """A config file resolved for ``robot`` (``studio.task.config.read_config``)."""
        data = read_config(path, robot)
        ppo, train = data.get("ppo", {}), data.get("train", {})
        if train.get("warm_start") == LEGACY_WARM_START:  # a run folder's from before the rename
            train = dict(train, warm_start="handmade")
        if "net_arch" in ppo:
            ppo = dict(ppo, net_arch=tuple(ppo["net_arch"]))
        return cls(
            env=LineFollowConfig.from_mapping(data.get("env", {})),
            ppo=replace(PPOConfig(), **ppo),
            train=replace(TrainConfig(), **train),
        )

    def to_toml(self) -> str:
        """The file that loads as this config (a run folder's ``config.toml``): each table's
        settings, then its own tables (``[env.reward]`` …); unset (None) settings left out."""
        lines: list[str] = []
        for table in ("env", "ppo", "train"):
            _toml_table(lines, table, asdict(getattr(self, table)))
        return "\n".join(lines)


def _toml_table(lines: list[str], name: str, values: dict[str, Any]) -> None:
    lines.append(f"[{name}]")
    inner = {key: value for key, value in values.items() if isinstance(value, dict)}
    for key, value in values.items():
        if value is not None and key not in inner:
            lines.append(f"{key} = {_toml_value(value)}")
    lines.append("")
    for key, value in inner.items():
        _toml_table(lines, f"{name}.{key}", value)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


DEFAULT_EXPERIMENT = "default"


def config_path(config: str | Path | None = None) -> Path:
    """A config file: a path to a .toml, or the name of a committed experiment
    (``studio/configs/NAME.toml``, e.g. ``straight``); default :data:`DEFAULT_EXPERIMENT`.
    Raises FileNotFoundError naming the committed experiments when there is neither."""
    if config is None:
        config = DEFAULT_EXPERIMENT
    path = Path(config)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such config file")
        return path
    named = CONFIG_DIR / f"{config}.toml"
    if not named.exists():
        known = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.toml")))
        raise FileNotFoundError(f"no config {config!r}: give a .toml path or one of {known}")
    return named
