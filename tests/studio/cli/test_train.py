"""``snakegait-studio train`` for real on a tiny budget: the run folder, the learning curve drawn
from the CSV after every evaluation, and the summary on stdout."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.image
import pytest

from studio.cli.app import main

TINY = """
[env]
max_steps = 20
[ppo]
n_envs = 2
n_steps = 32
batch_size = 64
n_epochs = 1
net_arch = [16]
[train]
total_timesteps = 128
vec_env = "dummy"
eval_every = 64
"""


def test_train_draws_its_learning_curve_and_prints_its_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    config = tmp_path / "tiny.toml"
    config.write_text(TINY)
    out = tmp_path / "run"
    argv = ["train", "--robot", "seels", "--config", str(config), "--out", str(out)]
    monkeypatch.setattr("sys.argv", ["snakegait-studio", *argv])  # command.txt records it
    assert main([*argv, "--seed", "2"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["out"] == str(out)
    rows = list(csv.DictReader((out / "learning_curve.csv").open()))
    assert len(rows) >= 2  # the untrained policy, then every eval_every steps
    png = out / "learning_curve.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, _ = matplotlib.image.imread(png).shape
    assert height > 100 and width > 100
    drawn = png.stat().st_mtime_ns
    assert main(["train", "--resume", str(out), "--total-timesteps", "256"]) == 0
    assert len(list(csv.DictReader((out / "learning_curve.csv").open()))) > len(rows)
    assert png.stat().st_mtime_ns > drawn  # redrawn with the resumed run's evaluations
