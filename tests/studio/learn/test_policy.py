"""A policy as a function of its env: the env it ran in (its run's config on the nominal model),
its hash, and its action, for a trained ``.zip`` and for the hand-made gait."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from studio.learn.config import ExperimentConfig
from studio.learn.policy import (
    HANDMADE,
    LEGACY_HANDMADE,
    env_config,
    handmade_config,
    names_handmade,
    policy_in_env,
)
from studio.task import LineFollowConfig
from studio.task.rollout import file_hash

ZOO = Path(__file__).resolve().parents[3] / "studio" / "zoo"
ROBUST = ZOO / "eels-smooth-robust"  # trained with µ and start-yaw draws at a 5 ms step


def test_a_run_policy_runs_in_its_own_config_on_the_nominal_model() -> None:
    trained = LineFollowConfig.from_toml(ROBUST / "config.toml")
    assert trained.randomisation.friction_range is not None and trained.randomisation.start_yaw
    assert trained.physics_dt > 0
    config = env_config(ROBUST / "policy.zip", None)
    assert config == trained.nominal()  # every other setting is the run's own
    assert config.randomisation.friction_range is None and not config.randomisation.start_yaw
    assert config.physics_dt == 0.0


def test_an_explicit_config_wins_at_the_description_step(tmp_path: Path) -> None:
    explicit = tmp_path / "env.toml"
    explicit.write_text("[env]\ncorridor = 7.0\nphysics_dt = 0.005\nrandomize_start_yaw = true\n")
    config = env_config(ROBUST / "policy.zip", explicit)
    assert config.corridor == 7.0 and config.physics_dt == 0.0
    assert config.randomisation.start_yaw  # as given: only the step is the description's
    lone = tmp_path / "policy.zip"  # no config.toml beside it: the defaults
    assert env_config(lone, None) == LineFollowConfig().nominal()


def test_a_trained_policy_acts_deterministically_and_is_named_by_its_hash() -> None:
    env, act, digest = policy_in_env("eels", ROBUST / "policy.zip")
    assert digest == file_hash(ROBUST / "policy.zip")
    obs, _ = env.reset(seed=0)
    first, again = np.asarray(act(obs)), np.asarray(act(obs))
    assert first.shape == env.action_space.shape
    np.testing.assert_array_equal(first, again)
    other = np.asarray(act(np.zeros_like(obs)))
    assert not np.array_equal(first, other)  # a function of the observation


def test_the_hand_made_gait_has_no_hash_and_its_own_env(tmp_path: Path) -> None:
    env, act, digest = policy_in_env("seels", HANDMADE)
    assert digest is None and env.config == handmade_config()
    assert env.config.setpoint_hold == "linear" and env.config.corridor == 50.0
    obs, _ = env.reset(seed=0)
    assert np.asarray(act(obs)).shape == env.action_space.shape
    explicit = tmp_path / "env.toml"
    explicit.write_text("[env]\ncorridor = 9.0\n")
    env, _, _ = policy_in_env("seels", HANDMADE, explicit)
    assert env.config == replace(LineFollowConfig(), corridor=9.0)


def test_the_hand_made_gaits_old_name_still_runs_it() -> None:
    """``openloop`` (its name until 2026-12-21, in run folders and notes) is the same policy."""
    assert names_handmade(HANDMADE) and names_handmade(LEGACY_HANDMADE)
    assert not names_handmade("handmade.zip") and not names_handmade(Path("runs/openloop.zip"))
    env, act, digest = policy_in_env("seels", HANDMADE)
    old_env, old_act, old_digest = policy_in_env("seels", LEGACY_HANDMADE)
    assert digest is None and old_digest is None and old_env.config == env.config
    obs, _ = env.reset(seed=0)
    old_obs, _ = old_env.reset(seed=0)
    for _ in range(5):
        np.testing.assert_array_equal(act(obs), old_act(old_obs))


def test_a_first_stage_run_folder_with_the_old_warm_start_name_loads() -> None:
    """zoo/eels was trained with ``warm_start = "openloop"``: read as the hand-made gait."""
    assert 'warm_start = "openloop"' in (ZOO / "eels" / "config.toml").read_text()
    config = ExperimentConfig.load(ZOO / "eels" / "config.toml", "eels")
    assert config.train.warm_start == "handmade"
    assert 'warm_start = "handmade"' in config.to_toml()


def test_a_missing_policy_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nothing\.zip: no such policy file"):
        policy_in_env("eels", tmp_path / "nothing.zip")
