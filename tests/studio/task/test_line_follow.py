from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from studio.learn.config import TrainConfig
from studio.task import ENV_IDS, LineFollowConfig, LineFollowEnv
from studio.task.config import RandomisationConfig


@pytest.mark.parametrize("robot", ["eels", "seels"])
def test_check_env_passes(robot: str) -> None:
    check_env(LineFollowEnv(robot), skip_render_check=True)


@pytest.mark.parametrize(("robot", "env_id"), sorted(ENV_IDS.items()))
def test_registered_ids(robot: str, env_id: str) -> None:
    env = gym.make(env_id)
    assert env.unwrapped.robot.name == robot
    obs, _ = env.reset(seed=1)
    assert obs.shape == (4 + 3 * 20,)
    assert env.action_space.shape == (20,)
    small = gym.make(env_id, config=LineFollowConfig(max_steps=3))
    small.reset(seed=0)
    truncated = [small.step(small.action_space.sample())[3] for _ in range(3)]
    assert truncated == [False, False, True]


def _rollout(seed: int, steps: int = 60) -> tuple[np.ndarray, np.ndarray]:
    env = LineFollowEnv("eels")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 20))
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


def test_same_seed_same_rollout_bit_for_bit() -> None:
    first, second = _rollout(11), _rollout(11)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    other = _rollout(12)
    assert not np.array_equal(first[0], other[0])


def test_observation_layout_and_reward_terms() -> None:
    env = LineFollowEnv("eels")
    obs, info = env.reset(seed=0)
    assert obs[0] == pytest.approx(1.0)  # p_0 = goal distance
    assert obs[1] == pytest.approx(0.0, abs=1e-9)  # on the line
    assert info["distance"] == pytest.approx(0.0, abs=1e-9)
    action = np.linspace(-0.5, 0.5, 20)
    obs, reward, _, _, info = env.step(action)
    n = 20
    np.testing.assert_allclose(
        obs[2 : 2 + n], env.physics.joint_positions() / env.action_range, rtol=1e-6
    )
    np.testing.assert_allclose(obs[4 + n : 4 + 2 * n], action, rtol=1e-6)
    np.testing.assert_allclose(
        obs[4 + 2 * n :], env.physics.joint_velocities() / env.rate_limits, rtol=1e-5, atol=1e-6
    )
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert set(info["reward_terms"]) == {"progress", "safety", "action", "heading"}
    assert info["reward_terms"]["action"] == pytest.approx(-0.05 * np.mean(action**2))
    assert env.action_range[0] == pytest.approx(math.pi)  # twist, not ±2π
    assert env.action_range[1] == pytest.approx(1.4)


def test_task_geometry_follows_the_chassis() -> None:
    env = LineFollowEnv("seels")
    env.reset(seed=0)
    data = env.physics.data
    data.qpos[1] += 1.5  # the whole robot 1.5 m along the line (world +y)
    data.qpos[0] += 0.3  # and 0.3 m off it
    mujoco.mj_forward(env.physics.model, data)
    p, d, psi = env._measure()
    assert p == pytest.approx(env.config.goal_distance - 1.5)
    assert d == pytest.approx(0.3)
    assert psi == pytest.approx(0.0, abs=1e-9)  # chassis axis 1 still along the line


def test_leaving_the_corridor_terminates() -> None:
    env = LineFollowEnv("eels", LineFollowConfig(corridor=0.02))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 20))
        if terminated:
            break
    assert terminated and not truncated
    assert info["left_corridor"] and not info["reached_goal"]


def test_divergence_ends_the_episode_with_a_reason() -> None:
    env = LineFollowEnv("eels")
    env.reset(seed=0)
    env.physics.data.qpos[12] = np.nan  # what a blown-up simulation looks like
    obs, reward, terminated, truncated, info = env.step(np.zeros(20))
    assert terminated and not truncated
    assert "MuJoCo warning" in info["diverged"] or "non-finite" in info["diverged"]
    assert reward == 0.0
    assert np.all(np.isfinite(obs))


def test_start_yaw_randomisation_turns_the_line_with_the_robot() -> None:
    env = LineFollowEnv(
        "eels",
        LineFollowConfig(
            randomisation=RandomisationConfig(start_yaw=True, friction_range=(0.5, 1.5))
        ),
    )
    _, info = env.reset(seed=3)
    yaw = math.atan2(env.line_direction[1], env.line_direction[0]) - math.pi / 2
    assert abs(yaw) > 1e-3  # not the default heading
    assert info["d"] == pytest.approx(0.0, abs=1e-9)
    assert info["psi"] == pytest.approx(0.0, abs=1e-9)
    mu = env.physics.model.geom_friction[0, 0]
    assert 0.5 <= mu <= 1.5 and mu != 1.0


def test_config_from_toml(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[env]\ncorridor = 3.0\nc1_safety = 0.2\n[ppo]\nn_steps = 8\n")
    config = LineFollowConfig.from_toml(path)
    assert (config.corridor, config.reward.c1_safety) == (3.0, 0.2)
    path.write_text("[env]\ncorridoor = 3.0\n")
    with pytest.raises(ValueError, match="unknown env settings: corridoor"):
        LineFollowConfig.from_toml(path)
    with pytest.raises(ValueError, match="whole multiple"):
        LineFollowEnv("eels", LineFollowConfig(policy_rate_hz=30.0))
    with pytest.raises(ValueError, match="runs at 100 Hz only"):
        LineFollowEnv("eels", LineFollowConfig(command_rate_hz=200.0))


def test_mode_settings_are_checked_against_their_declared_choices() -> None:
    with pytest.raises(ValueError, match=r"setpoint_hold is 'zero' or 'linear', got 'cubic'"):
        LineFollowConfig(setpoint_hold="cubic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"vec_env is 'batch', 'blocks', 'subproc' or 'dummy'"):
        TrainConfig(vec_env="threads")  # type: ignore[arg-type]
    assert LineFollowConfig(setpoint_hold="linear").setpoint_hold == "linear"
