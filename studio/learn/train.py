"""PPO gait search (stable-baselines3) on the line-following task.

``snakegait-studio train --robot eels --out DIR`` trains with the committed config of the robot
(``studio/configs/<robot>.toml``: ``[env]`` task and reward settings, ``[ppo]`` hyper-parameters,
``[train]`` budget and cadence).  DIR receives:

* ``config.toml`` (the settings used), ``command.txt``
* ``checkpoint.zip`` every ``checkpoint_minutes`` (``--resume DIR`` continues from it)
* ``learning_curve.csv``: timesteps, wall time, training reward, and the deterministic
  evaluation rollout's sidewinding metrics (``learning_curve.png`` beside it is drawn from it by
  the command line, ``studio.view.curves``)
* ``warm_start.json``: the behaviour-cloning losses, when ``[train] warm_start`` is set
  (``studio.learn.warmstart``)
* ``best_policy.zip`` + ``best_metrics.json``: the best evaluation by counting speed *among
  rollouts that pass the sidewinding metrics* (none is written until one passes).  With
  ``[train] speed_tie`` > 0, an evaluation within that many m/s of the fastest passing one counts
  as a tie and wins it by a smaller lateral divergence: the 20 m goal caps the counting speed at
  goal / episode length, so every policy that reaches the goal ties on speed alone.

``[train] init_policy`` starts PPO from a saved policy's parameters instead of a random network
(a fine-tuning stage: e.g. a zoo policy trained with other reward weights; the observation and
action spaces must match).  A relative path is taken from the folder holding the studio package.
"""

from __future__ import annotations

import csv
import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.errors import ConfigError
from studio.extras import require
from studio.learn.config import (
    ExperimentConfig,
)
from studio.learn.evaluation import (
    deterministic_report,
    distilled_better,
    evaluate_policy,
    is_better,
    policy_better,
)
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.metrics import SidewindingReport

# The base class is needed as the module is imported (the rule is in studio.extras).
if TYPE_CHECKING:
    from stable_baselines3.common.callbacks import BaseCallback
else:
    BaseCallback = require("stable_baselines3.common.callbacks").BaseCallback


def _make_env(
    robot: str, config: LineFollowConfig, seed: int, monitor: bool = True
) -> Callable[[], Any]:
    def build() -> Any:
        require("torch").set_num_threads(1)
        env: Any = LineFollowEnv(robot, config)
        if monitor:  # the episode returns for the learning curve
            env = require("stable_baselines3.common.monitor").Monitor(env)
        env.reset(seed=seed)
        return env

    return build


CSV_FIELDS = (
    "timesteps",
    "wall_s",
    "train_reward",
    "counting_speed",
    "distance",
    "passes",
    "travel_angle_deg",
    "mean_contacts",
    "max_link_height",
    "full_rolls",
    "spectral_concentration",
    "lateral_divergence",
    "max_abs_twist",
    "steps",
    # select_on = "distilled" only (studio.learn.evaluation.Evaluation.row):
    "clamp_share",
    "power_below_2hz",
    "draws_pass",
    "worst_divergence",
    "worst_distance",
    "distilled_certified",
    "distilled_distance",
    "distilled_ratio",
    "distilled_divergence",
)


def train(
    robot: str,
    out: Path,
    config: ExperimentConfig,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    on_evaluation: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train (or resume) a policy; returns a summary.  ``on_evaluation`` gets every
    evaluation's learning-curve row, with ``kept``: whether it became the best policy.  Raises
    FileExistsError on a non-empty ``out`` unless resuming."""
    sb3 = require("stable_baselines3")
    torch = require("torch")
    load_robot(robot)  # fail early on a bad robot name
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / "checkpoint.zip"
    if resume and not checkpoint.exists():
        raise FileNotFoundError(f"{out}: nothing to resume (no checkpoint.zip)")
    if not resume and any(out.iterdir()):
        raise FileExistsError(f"{out} is not empty; use --resume {out} or another --out")
    if not resume:
        (out / "config.toml").write_text(config.to_toml())
        (out / "command.txt").write_text(shlex.join(sys.argv) + f"\nseed {seed}\n")
    if resume:
        torch.set_num_threads(config.train.torch_threads)
        vec = make_vec_env(robot, config, seed)
        model = sb3.PPO.load(checkpoint, env=vec, device="cpu")
    else:
        model = new_model(robot, config, seed)
        if config.train.warm_start != "none":
            _warm_start(model, robot, config, seed, out)
        init = config.train.init_policy_path()
        if init is not None:
            _load_parameters(model, init)
    evaluations = _Evaluations(out, robot, config, on_evaluation)
    bar = _Bar(config.train.total_timesteps, evaluations) if progress else None
    callbacks = [evaluations, _Checkpoints(checkpoint, config.train.checkpoint_minutes)]
    callbacks += [bar] if bar is not None else []
    remaining = max(config.train.total_timesteps - model.num_timesteps, 0)
    try:
        model.learn(
            remaining,
            callback=require("stable_baselines3.common.callbacks").CallbackList(callbacks),
            reset_num_timesteps=not resume,
        )
    finally:
        model.save(checkpoint)
        model.get_env().close()
        if bar is not None:
            bar.bar.close()
    return evaluations.summary()


def make_vec_env(robot: str, config: ExperimentConfig, seed: int) -> Any:
    """The vectorised env ``[train] vec_env`` names, ``[ppo] n_envs`` copies seeded from
    ``seed``."""
    from studio.learn.vecenv import BlockVecEnv

    vec_env = require("stable_baselines3.common.vec_env")

    settings = config.train
    batched = settings.vec_env == "batch"
    factories = [
        _make_env(robot, config.env, seed * 1000 + i, monitor=not batched)
        for i in range(config.ppo.n_envs)
    ]
    if batched:
        batch = BlockVecEnv(factories, shares=1, batched=True)  # the physics on every core
        return vec_env.VecMonitor(batch)
    if settings.vec_env == "blocks":
        return BlockVecEnv(factories, shares=settings.vec_blocks)
    if settings.vec_env == "subproc":
        return vec_env.SubprocVecEnv(factories, start_method="forkserver")
    return vec_env.DummyVecEnv(factories)


def new_model(robot: str, config: ExperimentConfig, seed: int) -> Any:
    """A fresh SB3 PPO over :func:`make_vec_env` with the ``[ppo]`` settings (torch on
    ``[train] torch_threads`` threads)."""
    sb3 = require("stable_baselines3")
    require("torch").set_num_threads(config.train.torch_threads)
    p = config.ppo
    return sb3.PPO(
        "MlpPolicy",
        make_vec_env(robot, config, seed),
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        learning_rate=p.learning_rate,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        max_grad_norm=p.max_grad_norm,
        policy_kwargs={"net_arch": list(p.net_arch), "log_std_init": p.log_std_init},
        seed=seed,
        device="cpu",
        verbose=0,
    )


def _load_parameters(model: Any, path: Path) -> None:
    """The policy network of the saved model at ``path`` into ``model``.

    Raises FileNotFoundError, or ValueError if it does not fit: other observation or action
    spaces (joint count, residual phase inputs) or another network.  Two robots with the same
    joint count fit each other's networks: which robot a policy is for is the config's to say.
    """
    if not path.is_file():
        raise FileNotFoundError(f"init_policy {path}: no such file")
    save_util = require("stable_baselines3.common.save_util")
    data, _, _ = save_util.load_from_zip_file(path, device="cpu", load_data=True)
    for space in ("observation_space", "action_space"):
        theirs, ours = data.get(space), getattr(model, space)
        if theirs != ours:
            raise ConfigError(
                f"init_policy {path} does not fit this run: its {space} is "
                f"{theirs}, this run's {ours}"
            )
    try:
        model.set_parameters(str(path), exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as exc:
        raise ConfigError(f"init_policy {path} does not fit this run's policy: {exc}") from exc


def _warm_start(model: Any, robot: str, config: ExperimentConfig, seed: int, out: Path) -> None:
    from studio.learn.warmstart import clone, collect_demonstrations

    t = config.train
    started = time.monotonic()
    path = t.warm_start_gait_path()
    gait = load_gait(path) if path is not None else None
    demos = collect_demonstrations(
        robot,
        replace(config.env, corridor=t.warm_start_corridor),
        t.warm_start_episodes,
        t.warm_start_noise,
        config.ppo.gamma,
        seed=seed,
        ramp_in=t.warm_start_ramp,
        gait=gait,
    )
    losses = clone(model, demos, t.warm_start_epochs, seed=seed)
    losses["wall_s"] = round(time.monotonic() - started, 1)
    (out / "warm_start.json").write_text(json.dumps(losses, indent=2) + "\n")


class _Checkpoints(BaseCallback):
    """``checkpoint.zip`` every ``[train] checkpoint_minutes`` of wall time (the run's own end
    saves one too): what ``--resume`` carries on from."""

    def __init__(self, path: Path, minutes: float) -> None:
        super().__init__()
        self.path, self.seconds = path, 60.0 * minutes
        self.last = time.monotonic()

    def _on_step(self) -> bool:
        now = time.monotonic()
        if now - self.last > self.seconds:
            self.model.save(self.path)
            self.last = now
        return True


class _Evaluations(BaseCallback):
    """Every ``[train] eval_every`` steps (the untrained policy first): the deterministic
    evaluation (:func:`studio.learn.evaluation.deterministic_report`, or its
    :func:`~studio.learn.evaluation.evaluate_policy` when selecting on more than speed), a row
    of ``learning_curve.csv``, and ``best_policy.zip`` / ``best_metrics.json`` when the row
    beats the kept one (see the module text); ``on_evaluation`` gets the row."""

    def __init__(
        self,
        out: Path,
        robot: str,
        config: ExperimentConfig,
        on_evaluation: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        super().__init__()
        self.out, self.robot, self.config = out, robot, config
        self.on_evaluation = on_evaluation
        self.csv_path = out / "learning_curve.csv"
        self.best_speed = -math.inf
        self.best_divergence = math.inf
        self.best_score: tuple[bool, bool, float] | None = None
        self.last: SidewindingReport | None = None  # the newest evaluation's report
        best = out / "best_metrics.json"
        if best.exists():
            kept = json.loads(best.read_text())
            self.best_speed = kept["counting_speed"]
            self.best_divergence = kept["lateral_divergence"]
            if "score" in kept:
                self.best_score = tuple(kept["score"])
        # The fastest passing evaluation so far: the tie band hangs from it (on resume, from
        # the learning curve), so a chain of ties cannot creep down in speed.
        self.top_speed = max(
            [float(r["counting_speed"]) for r in self._rows() if r["passes"] == "True"],
            default=self.best_speed,
        )
        self.started = time.monotonic()
        self.wall_offset = self._previous_wall()
        self.next_eval = 0

    def _rows(self) -> list[dict[str, str]]:
        if not self.csv_path.exists():
            return []
        with self.csv_path.open(newline="") as handle:
            return list(csv.DictReader(handle))

    def _previous_wall(self) -> float:
        rows = self._rows()
        return float(rows[-1]["wall_s"]) if rows else 0.0

    def _on_training_start(self) -> None:
        self.next_eval = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            self.next_eval = self.num_timesteps + self.config.train.eval_every
            self._evaluate()
        return True

    def _train_reward(self) -> float:
        infos = self.model.ep_info_buffer
        return float(np.mean([i["r"] for i in infos])) if infos else float("nan")

    def _evaluate(self) -> None:
        t = self.config.train
        evaluation = None
        if t.select_on != "speed":
            evaluation = evaluate_policy(
                lambda obs: self.model.predict(obs, deterministic=True)[0],
                self.robot,
                self.config.env,
                seed=t.eval_seed,
                draws=t.eval_draws,
                distil_k=t.distil_k,
            )
            report = evaluation.report
        else:
            report = deterministic_report(self.model, self.robot, self.config.env, t.eval_seed)
        wall = self.wall_offset + time.monotonic() - self.started
        row = {
            "timesteps": self.num_timesteps,
            "wall_s": round(wall, 1),
            "train_reward": round(self._train_reward(), 3),
        }
        row.update(
            {
                k: (round(v, 4) if isinstance(v, float) else v)
                for k, v in report.as_dict().items()
                if k in CSV_FIELDS
            }
        )
        if evaluation is not None:
            row.update(evaluation.row())
        new = not self.csv_path.exists()
        with self.csv_path.open("a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=CSV_FIELDS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        if evaluation is not None:
            rule = distilled_better if t.select_on == "distilled" else policy_better
            better = rule(evaluation, self.best_score)
        else:
            better = report.passes and self._better(report)
        if report.passes:
            self.top_speed = max(self.top_speed, report.counting_speed)
        if better:
            self.best_speed = report.counting_speed
            self.best_divergence = report.lateral_divergence
            self.model.save(self.out / "best_policy.zip")
            best: dict[str, Any] = dict(report.as_dict(), timesteps=self.num_timesteps, wall_s=wall)
            if evaluation is not None:
                self.best_score = (
                    evaluation.score() if t.select_on == "distilled" else evaluation.policy_score()
                )
                best.update(evaluation.row(), score=list(self.best_score))
            (self.out / "best_metrics.json").write_text(json.dumps(best, indent=2) + "\n")
        self.last = report
        if self.on_evaluation is not None:
            self.on_evaluation(dict(row, kept=better))

    def _better(self, report: SidewindingReport) -> bool:
        """Whether a passing evaluation beats the kept one (see the module's docstring)."""
        return is_better(
            report.counting_speed,
            report.lateral_divergence,
            self.best_speed,
            self.best_divergence,
            self.top_speed,
            self.config.train.speed_tie,
        )

    def summary(self) -> dict[str, Any]:
        return {"best_counting_speed": self.best_speed, "out": str(self.out)}


class _Bar(BaseCallback):
    """The progress bar (tqdm, on stderr): timesteps of the budget, and the newest evaluation
    and the kept policy's speed from ``evaluations``."""

    def __init__(self, total: int, evaluations: _Evaluations) -> None:
        super().__init__()
        self.bar = require("tqdm").tqdm(total=total, unit="step", smoothing=0.05)
        self.evaluations = evaluations
        self.shown: SidewindingReport | None = None

    def _on_step(self) -> bool:
        self.bar.update(self.num_timesteps - self.bar.n)
        report, best = self.evaluations.last, self.evaluations.best_speed
        if report is not None and report is not self.shown:
            self.shown = report
            self.bar.set_postfix(
                eval_speed=f"{report.counting_speed:.2f}m/s",
                sidewinding="yes" if report.passes else "no",
                best=f"{best:.2f}" if best > -math.inf else "-",
            )
        return True


def run_robot(out: Path) -> str:
    """The robot a run in ``out`` was started for (from its ``command.txt``)."""
    try:
        words = shlex.split((out / "command.txt").read_text().splitlines()[0])
        return words[words.index("--robot") + 1]
    except (OSError, IndexError, ValueError) as exc:
        raise ConfigError(
            f"{out}: cannot tell the run's robot from command.txt; pass --robot"
        ) from exc
