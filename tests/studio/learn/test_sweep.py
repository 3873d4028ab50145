"""studio.learn.sweep: seeds × grid points trained on Ray Tune (a real local Ray, and a head the
test starts), each trial a run folder, the best policy per seed by the selection rule."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from studio.errors import ConfigError
from studio.learn.config import ExperimentConfig, TrainConfig, config_path
from studio.learn.sweep import Trial, best_per_seed, parse_grid, parse_seeds, with_settings

ROOT = Path(__file__).resolve().parents[3]
RAY = Path(sys.executable).parent / "ray"

# A sweep a test can afford: the robust SEELS policy as each trial's start (its first
# evaluation sidewinds, so every trial keeps a policy), two envs, one short PPO update.
TINY = """\
[env]
max_steps = 120
signed_lateral = true
setpoint_hold = "linear"
[ppo]
n_envs = 2
n_steps = 32
batch_size = 64
n_epochs = 1
net_arch = [128, 128]
log_std_init = -1.6
learning_rate = 1e-5
[train]
total_timesteps = 64
eval_every = 1000
vec_env = "dummy"
init_policy = "studio/zoo/seels-robust/policy.zip"
"""


def test_seeds_and_grids_are_read_as_written() -> None:
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5, 1,3-4,1") == [5, 1, 3, 4]
    for bad in ("", "a", "3-1", "1-2-3"):
        with pytest.raises(ConfigError, match="seeds"):
            parse_seeds(bad)
    grid = parse_grid(["ppo.learning_rate=1e-4,3e-5", "ppo.net_arch=[64,64],[128,128]"])
    assert grid == {"ppo.learning_rate": [1e-4, 3e-5], "ppo.net_arch": [[64, 64], [128, 128]]}
    # env's own tables by their dotted names; a flat name of before the grouping as that
    grouped = parse_grid(["env.reward.c1_safety=0.5,1", "env.observation=state,clock"])
    assert grouped == {"env.reward.c1_safety": [0.5, 1], "env.observation.mode": ["state", "clock"]}
    for bad, message in (
        ("env.reward.c99=1", "no setting 'reward.c99'"),
        ("env.reward=1", "no setting 'reward'"),
        ("learning_rate=1", "TABLE.KEY"),
        ("net.lr=1", "env, ppo or train"),
        ("ppo.lr=1", "no setting 'lr'"),
        ("ppo.n_envs=", "TABLE.KEY"),
    ):
        with pytest.raises(ConfigError, match=message):
            parse_grid([bad])
    config = ExperimentConfig.load(config_path("default"), "seels")
    changed = with_settings(config, {"ppo.net_arch": [64, 64], "env.reward.c1_safety": 0.5})
    assert changed.ppo.net_arch == (64, 64) and changed.env.reward.c1_safety == 0.5
    with pytest.raises(ConfigError, match="vec_env is"):
        with_settings(config, {"train.vec_env": "threads"})
    with pytest.raises(ConfigError, match="corridor"):
        with_settings(config, {"env.corridor": -1.0})


def _trial(name: str, seed: int, **best: object) -> Trial:
    return Trial(name, seed, {}, Path(name), dict(best) if best else None)


def test_the_best_per_seed_follows_the_runs_own_selection_rule() -> None:
    settings = TrainConfig(speed_tie=0.05)
    trials = [
        # scored runs: the higher (passes, keeps, -divergence) wins; a tie keeps the first
        _trial("a", 0, score=[True, True, -0.4], counting_speed=1.0, lateral_divergence=0.4),
        _trial("b", 0, score=[True, True, -0.2], counting_speed=0.8, lateral_divergence=0.2),
        _trial("c", 0, score=[True, True, -0.2], counting_speed=0.9, lateral_divergence=0.2),
        # speed runs: within the tie band of the fastest the straighter wins
        _trial("d", 1, counting_speed=1.00, lateral_divergence=0.5),
        _trial("e", 1, counting_speed=0.97, lateral_divergence=0.3),
        _trial("f", 1, counting_speed=0.80, lateral_divergence=0.1),
        _trial("g", 2),  # kept nothing
    ]
    best = best_per_seed(trials, settings)
    assert {seed: t.name if t else None for seed, t in best.items()} == {0: "b", 1: "e", 2: None}


def _tiny_config(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def _sweep(tmp_path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            *(sys.executable, "-m", "studio", "sweep", str(_tiny_config(tmp_path))),
            *("--robot", "seels", "--seeds", "0-1", "--cpus-per-trial", "1"),
            *("--out", str(out), *extra),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={**os.environ, "PYTHONPATH": str(ROOT), "RAY_USAGE_STATS_ENABLED": "0"},
    )


def _check_sweep(out: Path, done: subprocess.CompletedProcess[str]) -> None:
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["seed0", "seed1"]
    for run in runs:
        folder = out / "runs" / run
        for name in ("config.toml", "checkpoint.zip", "learning_curve.csv", "best_policy.zip"):
            assert (folder / name).exists(), f"{run}: no {name}"
    table = json.loads((out / "sweep.json").read_text())
    assert table["best_per_seed"] == {"0": "seed0", "1": "seed1"}
    assert "| 0 | seed0 |" in (out / "sweep.md").read_text()
    assert "2 trials, 2 kept a policy" in done.stdout
    assert (out / "tune").is_dir()  # Tune's own record of the trials


@pytest.mark.slow
def test_a_two_seed_sweep_on_a_local_ray(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    _check_sweep(out, _sweep(tmp_path, out))


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.slow
def test_the_same_sweep_on_a_ray_head_given_by_address(tmp_path: Path) -> None:
    port = _free_port()
    head = subprocess.Popen(  # a cluster of one node, as `ray start --head` makes one
        [
            *(str(RAY), "start", "--head", "--block", "--port", str(port)),
            *("--num-cpus", "2", "--include-dashboard=false", "--disable-usage-stats"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"},
    )
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.monotonic() + 120
        while subprocess.run(
            [str(RAY), "status", "--address", address], capture_output=True, check=False
        ).returncode:
            assert head.poll() is None, "the Ray head exited"
            assert time.monotonic() < deadline, "the Ray head did not come up in 120 s"
            time.sleep(1.0)
        out = tmp_path / "sweep"
        _check_sweep(out, _sweep(tmp_path, out, "--address", address))
    finally:
        head.send_signal(signal.SIGTERM)  # the head's --block ends its own processes
        head.wait(timeout=60)
