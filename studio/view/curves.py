"""A training run's learning curve drawn from its ``learning_curve.csv`` (written by
``studio.learn.train``): the evaluations' counting speed, the sidewinding ones marked, and the
training reward, against timesteps."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from studio.extras import require


def plot_learning_curve(csv_path: Path, png_path: Path) -> None:
    """Evaluation counting speed (passing rollouts marked) and training reward vs timesteps."""
    require("matplotlib").use("Agg")  # before pyplot is imported
    plt = require("matplotlib.pyplot")

    rows = list(csv.DictReader(csv_path.open()))
    if not rows:
        return
    steps = np.array([float(r["timesteps"]) for r in rows])
    speed = np.array([float(r["counting_speed"]) for r in rows])
    passes = np.array([r["passes"] == "True" for r in rows])
    reward = np.array([float(r["train_reward"]) for r in rows])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.plot(steps, speed, color="0.6", label="evaluation")
    top.scatter(steps[passes], speed[passes], color="tab:green", s=12, label="sidewinding")
    top.set_ylabel("counting speed (m/s)")
    top.legend(loc="best")
    bottom.plot(steps, reward, color="tab:blue")
    bottom.set_ylabel("mean episode reward")
    bottom.set_xlabel("timesteps")
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
