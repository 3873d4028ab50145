"""``snakegait-studio train``: a PPO run from an experiment config, new or resumed."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

from studio.learn.config import ExperimentConfig, config_path
from studio.learn.train import run_robot, train
from studio.view.curves import plot_learning_curve


def main_train(
    robot: str | None,
    out: Path,
    config: str | Path | None,
    seed: int,
    resume: bool,
    total_timesteps: int | None,
) -> int:
    """Train ``robot`` into ``out`` (or resume the run there) and print its summary (JSON)."""
    if robot is None:
        robot = run_robot(out)
    if resume:
        settings = ExperimentConfig.load(out / "config.toml")
    else:
        settings = ExperimentConfig.load(config_path(config), robot)
    if total_timesteps is not None:
        settings = replace(settings, train=replace(settings.train, total_timesteps=total_timesteps))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    curve = out / "learning_curve.csv"

    def draw(_: dict[str, object]) -> None:  # after every evaluation, so a run can be watched
        plot_learning_curve(curve, out / "learning_curve.png")

    summary = train(robot, out, settings, seed=seed, resume=resume, on_evaluation=draw)
    print(json.dumps(summary))
    return 0
