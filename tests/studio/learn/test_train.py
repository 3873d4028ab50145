from __future__ import annotations

import csv
import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from studio.cli.app import main
from studio.learn.config import CONFIG_DIR, ExperimentConfig, TrainConfig, config_path
from studio.learn.evaluation import is_better
from studio.learn.train import train
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import RewardConfig


@pytest.mark.parametrize("robot", ["eels", "seels"])
def test_committed_configs_load(robot: str) -> None:
    config = ExperimentConfig.load(config_path(), robot)
    assert config.env.shaping.c8_roll > 0  # the anti-rolling shaping is on
    assert config.ppo.n_envs >= 1
    text = config.to_toml()
    assert "[env]" in text and "[ppo]" in text and "[train]" in text


def test_config_round_trips_through_the_run_directory(tmp_path: Path) -> None:
    config = ExperimentConfig.load(config_path(), "eels")
    path = tmp_path / "config.toml"
    path.write_text(config.to_toml())
    assert ExperimentConfig.load(path) == config


def _distance(model: PPO, config: LineFollowConfig) -> float:
    env = LineFollowEnv("seels", config)
    obs, _ = env.reset(seed=0)
    info = {"distance": 0.0}
    for _ in range(config.max_steps):
        obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        if terminated or truncated:
            break
    return float(info["distance"])


@pytest.mark.slow
def test_ppo_learns_to_move_on_a_reduced_task() -> None:
    # Reduced task: 2 s episodes, progress reward only.  Measured: 0.00 m before, ~0.7 m after
    # 16k steps (17 s on this machine).
    config = LineFollowConfig(
        max_steps=40, reward=RewardConfig(c1_safety=0.0, c3_action=0.0, c4_heading=0.0)
    )
    vec = DummyVecEnv([lambda: Monitor(LineFollowEnv("seels", config)) for _ in range(4)])
    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=128,
        batch_size=256,
        n_epochs=10,
        learning_rate=1e-3,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [64, 64], "log_std_init": -0.5},
    )
    before = _distance(model, config)
    model.learn(16_384)
    after = _distance(model, config)
    assert after > 0.3, f"moved {after:.2f} m after training (before: {before:.2f} m)"
    assert after > before + 0.25


def test_train_writes_its_artefacts_and_resumes(tmp_path: Path) -> None:
    config = ExperimentConfig.load(config_path(), "seels")
    config = replace(
        config,
        env=replace(config.env, max_steps=20),
        ppo=replace(config.ppo, n_envs=2, n_steps=32, batch_size=64, n_epochs=1, net_arch=(16,)),
        train=replace(config.train, total_timesteps=128, vec_env="dummy", eval_every=64),
    )
    out = tmp_path / "run"
    train("seels", out, config, seed=1, progress=False)
    names = {p.name for p in out.iterdir()}
    assert {
        "config.toml",
        "command.txt",
        "checkpoint.zip",
        "learning_curve.csv",
    } <= names
    assert "learning_curve.png" not in names  # drawn by the command line (studio.view.curves)
    rows = list(csv.DictReader((out / "learning_curve.csv").open()))
    steps = [int(r["timesteps"]) for r in rows]
    assert steps[0] <= 2  # the untrained policy is evaluated first
    assert any(s >= 64 for s in steps)
    with pytest.raises(FileExistsError, match="not empty"):
        train("seels", out, config, progress=False)
    longer = replace(config, train=replace(config.train, total_timesteps=256))
    train("seels", out, longer, seed=1, resume=True, progress=False)
    rows = list(csv.DictReader((out / "learning_curve.csv").open()))
    assert int(rows[-1]["timesteps"]) > 128
    if (out / "best_metrics.json").exists():
        assert json.loads((out / "best_metrics.json").read_text())["passes"] is True


def test_cli_rollout_of_a_trained_policy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = LineFollowConfig(max_steps=10)
    vec = DummyVecEnv([lambda: LineFollowEnv("eels", config)])
    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=16,
        batch_size=16,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [8]},
    )
    policy = tmp_path / "p.zip"
    model.save(policy)
    out = tmp_path / "r.npz"
    assert (
        main(["rollout", str(policy), "--robot", "eels", "--steps", "10", "--out", str(out)]) == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["steps"] == 10
    assert report["rollout_hash"].startswith("sha256:")
    assert out.exists()
    assert main(["rollout", str(tmp_path / "none.zip"), "--robot", "eels", "--out", str(out)]) == 2
    np.testing.assert_array_equal(np.load(out)["joint_names"][:2], ["twist_00", "bend_00"])


def test_best_policy_rule_breaks_speed_ties_by_lateral_divergence() -> None:
    inf = math.inf
    # (speed, divergence) against the kept (speed, divergence) and the fastest so far.
    assert is_better(0.60, 2.0, -inf, inf, -inf, 0.01)  # the first passing one
    assert is_better(0.70, 2.0, 0.60, 0.4, 0.60, 0.01)  # faster, beyond the band
    assert not is_better(0.59, 0.1, 0.60, 0.4, 0.60, 0.0)  # no band: slower loses
    assert is_better(0.665, 0.5, 0.668, 1.2, 0.668, 0.01)  # a tie, straighter
    assert not is_better(0.668, 1.3, 0.665, 1.2, 0.668, 0.01)  # a tie, less straight
    assert not is_better(0.668, 1.2, 0.668, 1.2, 0.668, 0.01)  # nothing beats itself
    # The band hangs from the fastest: ties cannot creep down in speed.
    assert not is_better(0.657, 0.1, 0.665, 0.5, 0.668, 0.01)
    # A faster one moves the band past the kept one, which then loses even if straighter.
    assert is_better(0.69, 0.9, 0.675, 0.5, 0.68, 0.01)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"vec_env": "threads"}, "vec_env"),
        ({"vec_blocks": 0}, "vec_blocks"),
        ({"speed_tie": -0.1}, "speed_tie"),
        ({"init_policy": "p.zip", "warm_start": "handmade"}, "both set"),
        ({"warm_start": "gait"}, "go together"),
        ({"warm_start_gait": "g.json"}, "go together"),
        ({"warm_start": "file"}, "warm_start is"),
    ],
)
def test_bad_train_settings_are_refused(settings: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrainConfig(**settings)  # type: ignore[arg-type]


def _tiny(config: ExperimentConfig, **train_settings: object) -> ExperimentConfig:
    return replace(
        config,
        env=replace(config.env, max_steps=20),
        ppo=replace(config.ppo, n_envs=2, n_steps=32, batch_size=64, n_epochs=1, net_arch=(16,)),
        train=replace(
            config.train, total_timesteps=64, vec_env="blocks", eval_every=10**6, **train_settings
        ),
    )


def test_a_run_starts_from_init_policy_and_refuses_one_that_does_not_fit(
    tmp_path: Path,
) -> None:
    config = _tiny(ExperimentConfig.load(config_path(), "seels"))
    train("seels", tmp_path / "first", config, seed=1, progress=False)
    saved = tmp_path / "first" / "checkpoint.zip"
    before = PPO.load(saved, device="cpu").policy.state_dict()
    # Zero learning rate: the second run's network must still be the first run's.
    frozen = replace(config.ppo, learning_rate=0.0)
    second = replace(_tiny(config, init_policy=str(saved)), ppo=frozen)
    train("seels", tmp_path / "second", second, seed=2, progress=False)
    after = PPO.load(tmp_path / "second" / "checkpoint.zip", device="cpu").policy.state_dict()
    for name, value in before.items():
        np.testing.assert_array_equal(after[name].numpy(), value.numpy(), err_msg=name)
    # A residual-mode run cannot start from an absolute-set-point network (2 more inputs).
    residual = ExperimentConfig.load(config_path("residual"), "eels")
    eels = _tiny(residual, init_policy=str(saved))
    with pytest.raises(ValueError, match="does not fit"):
        train("eels", tmp_path / "third", eels, progress=False)
    missing = _tiny(config, init_policy=str(tmp_path / "none.zip"))
    with pytest.raises(FileNotFoundError, match="init_policy"):
        train("seels", tmp_path / "fourth", missing, progress=False)


def test_committed_fine_tuning_configs_start_from_committed_zoo_policies() -> None:
    for name, robot in (("residual-straight", "eels"), ("straight", "eels"), ("straight", "seels")):
        config = ExperimentConfig.load(config_path(name), robot)
        path = config.train.init_policy_path()
        assert path is not None and path.is_file(), (name, robot)
        assert robot in path.parts[-2] and config.train.speed_tie > 0


def test_every_committed_experiment_loads_for_the_robots_it_is_for(tmp_path: Path) -> None:
    for path in sorted(CONFIG_DIR.glob("*.toml")):
        loaded = 0
        for robot in ("eels", "seels"):
            only = tomllib.loads(path.read_text()).get("experiment", {}).get("robots")
            if only is not None and robot not in only:
                with pytest.raises(ValueError, match="only, not"):
                    ExperimentConfig.load(path, robot)
                continue
            config = ExperimentConfig.load(path, robot)
            loaded += 1
            # What a run writes into its folder loads back the same, with no robot named.
            written = tmp_path / f"{path.stem}-{robot}.toml"
            written.write_text(config.to_toml())
            assert ExperimentConfig.load(written) == config, (path.name, robot)
        assert loaded >= 1, path.name


def test_config_files_by_name_per_robot_and_their_refusals(tmp_path: Path) -> None:
    assert config_path() == CONFIG_DIR / "default.toml"
    assert config_path("straight") == CONFIG_DIR / "straight.toml"
    with pytest.raises(FileNotFoundError, match=r"one of .*default"):
        config_path("no-such-experiment")
    with pytest.raises(FileNotFoundError, match="no such config"):
        config_path(tmp_path / "missing.toml")
    straight = config_path("straight")
    eels, seels = (ExperimentConfig.load(straight, robot) for robot in ("eels", "seels"))
    assert eels.train.init_policy.endswith("zoo/eels/policy.zip")
    assert seels.train.init_policy.endswith("zoo/seels/policy.zip")
    assert replace(eels, train=seels.train) == seels  # only the per-robot table differs
    with pytest.raises(ValueError, match="name the robot"):
        ExperimentConfig.load(straight)
    with pytest.raises(ValueError, match="for seels only, not eels"):
        ExperimentConfig.load(config_path("robust"), "eels")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robots.eels.reward]\nc1 = 1\n")
    with pytest.raises(ValueError, match=r"robots\.eels\.reward"):
        ExperimentConfig.load(bad, "eels")
    bad.write_text("[rewards]\nc1 = 1\n")
    with pytest.raises(ValueError, match="unknown tables rewards"):
        ExperimentConfig.load(bad, "eels")


def test_blocks_train_the_same_network_as_dummy(tmp_path: Path) -> None:
    base = _tiny(ExperimentConfig.load(config_path(), "seels"))
    weights = []
    for vec_env in ("dummy", "blocks"):
        config = replace(base, train=replace(base.train, vec_env=vec_env, total_timesteps=128))
        train("seels", tmp_path / vec_env, config, seed=3, progress=False)
        weights.append(PPO.load(tmp_path / vec_env / "checkpoint.zip").policy.state_dict())
    for name, value in weights[0].items():
        np.testing.assert_array_equal(weights[1][name].numpy(), value.numpy(), err_msg=name)


def test_a_run_knows_its_robot_for_resume(tmp_path: Path) -> None:
    from studio.learn.train import run_robot  # noqa: PLC0415

    (tmp_path / "command.txt").write_text(
        "snakegait-studio train --robot seels --config c.toml --out run\nseed 1\n"
    )
    assert run_robot(tmp_path) == "seels"
    (tmp_path / "command.txt").write_text("snakegait-studio train --out run\n")
    with pytest.raises(ValueError, match="pass --robot"):
        run_robot(tmp_path)
