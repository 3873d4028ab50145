"""Env options beyond the paper's: linear hold, the executor's tracking fault, warm start."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from shared.gaiteval import GaitCoefficients, coefficients, positions
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.search import gait_with
from studio.learn.warmstart import clone, collect_demonstrations, demonstration_period
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import ObservationConfig, ShapingConfig
from studio.task.handmade import FREQUENCY_HZ, open_loop_gait

CLOCK = ObservationConfig(mode="clock", clock_hz=0.5)


def clocked(config: LineFollowConfig, hz: float) -> LineFollowConfig:
    """``config`` with its clock observation at ``hz``."""
    return replace(config, observation=replace(config.observation, clock_hz=hz))


def test_linear_hold_sweeps_from_the_previous_setpoint() -> None:
    env = LineFollowEnv("seels", LineFollowConfig(setpoint_hold="linear"))
    env.reset(seed=0)
    trace: list[np.ndarray] = []
    env.physics.setpoint_trace = trace
    action = np.full(env.robot.n_joints, 0.1)
    env.step(action)
    target = action * env.action_range
    steps = np.diff(np.array([np.zeros(env.robot.n_joints), *trace]), axis=0)
    # Five equal steps of target / 5 (well inside the rate limit), not one jump.
    np.testing.assert_allclose(steps, np.tile(target / 5, (5, 1)), atol=1e-12)


def test_unknown_hold_is_refused() -> None:
    with pytest.raises(ValueError, match="setpoint_hold"):
        LineFollowConfig(setpoint_hold="cubic")


def test_tracking_fault_ends_the_episode_where_the_executor_would() -> None:
    shaping = ShapingConfig(
        terminate_on_tracking_fault=True, c10_tracking=1.0, tracking_fault_penalty=50.0
    )
    config = LineFollowConfig(shaping=shaping)
    env = LineFollowEnv("eels", config)
    env.reset(seed=0)
    # Full-range bang-bang set-points: the PD cannot follow, the executor's guard trips.
    for step in range(200):
        sign = 1.0 if (step // 4) % 2 else -1.0
        _, _, terminated, _, info = env.step(np.full(env.robot.n_joints, sign))
        if terminated:
            break
    assert info["tracking_fault"] and terminated
    assert info["reward_terms"]["tracking"] < 0
    assert info["reward_terms"]["tracking_fault"] == -50.0
    calm = LineFollowEnv("eels", config)
    calm.reset(seed=0)
    for _ in range(20):
        _, _, terminated, _, info = calm.step(np.zeros(calm.robot.n_joints))
    assert not terminated and not info["tracking_fault"]
    assert info["reward_terms"]["tracking_fault"] == 0.0


def test_clamp_penalty_costs_the_share_of_clamped_joint_cycles() -> None:
    env = LineFollowEnv(
        "seels", LineFollowConfig(shaping=ShapingConfig(c11_clamp=2.0), setpoint_hold="linear")
    )
    env.reset(seed=0)
    # A small step, swept over the policy step, is inside the rate limit: free.
    _, _, _, _, info = env.step(np.full(env.robot.n_joints, 0.05))
    assert info["reward_terms"]["clamp"] == 0.0
    before = info["guard_clamps"]
    # A full-range jump on every joint in one 50 ms step: held at 5 rad/s on each command cycle.
    _, _, _, _, info = env.step(np.ones(env.robot.n_joints))
    share = (info["guard_clamps"] - before) / (env.commands_per_step * env.robot.n_joints)
    assert share > 0.5
    assert info["reward_terms"]["clamp"] == pytest.approx(-2.0 * share)


def test_residual_mode_adds_the_action_to_the_hand_made_gait() -> None:
    config = LineFollowConfig(action_mode="residual", residual_range=0.25, base_ramp=1.0)
    env = LineFollowEnv("eels", config)
    plain = LineFollowEnv("eels")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (plain.observation_space.shape[0] + 2,)
    assert env.observation_space.contains(obs)
    gait = open_loop_gait(env.robot)
    n = env.robot.n_joints
    for step in range(1, 41):  # past the 1 s blend: 20 steps of 50 ms
        action = np.zeros(n) if step % 2 else np.linspace(-1.0, 1.0, n)
        t = step * config.policy_dt
        want = (gait(np.array([t]))[0] if t >= 1.0 else None, 0.25 * action)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
        if want[0] is not None:
            np.testing.assert_allclose(env.last_desired, want[0] + want[1], atol=1e-12)
        # The phase of the base gait rides along in the observation.
        angle = 2 * np.pi * FREQUENCY_HZ * t
        np.testing.assert_allclose(obs[-2:], [np.sin(angle), np.cos(angle)], atol=1e-6)


def test_unknown_action_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="action_mode"):
        LineFollowConfig(action_mode="torque")
    with pytest.raises(ValueError, match="residual_range"):
        LineFollowConfig(action_mode="residual", residual_range=0.0)


def test_behaviour_cloning_fits_the_open_loop_gait() -> None:
    config = LineFollowConfig(max_steps=60, corridor=50.0)
    demos = collect_demonstrations("seels", config, episodes=2, noise=0.05, gamma=0.99)
    assert demos.observations.shape[0] == demos.actions.shape[0] == 120
    vec = DummyVecEnv([lambda: LineFollowEnv("seels", config)])
    model = PPO("MlpPolicy", vec, seed=0, device="cpu", n_steps=64, batch_size=64)
    before = clone(model, demos, epochs=0)
    after = clone(model, demos, epochs=20)
    assert np.isnan(before["actor_mse"])
    variance = float(demos.actions.var(axis=0).mean())
    assert after["actor_mse"] < 0.2 * variance  # the clone explains most of the motion


def test_clock_observation_is_the_phase_alone_and_its_setpoints_ramp_in() -> None:
    config = LineFollowConfig(max_steps=80, observation=CLOCK, base_ramp=2.0)
    env = LineFollowEnv("seels", config)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == (2,)
    np.testing.assert_allclose(obs, [0.0, 1.0], atol=1e-7)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    desired = []
    for step in range(1, 61):
        obs, *_ = env.step(action)
        angle = 2 * np.pi * 0.5 * step * config.policy_dt
        np.testing.assert_allclose(obs, [np.sin(angle), np.cos(angle)], atol=1e-6)
        desired.append(env._previous_desired.copy())
    target = 0.5 * env.action_range
    # Blended in from rest over base_ramp (2 s = 40 steps), never past the target, then held.
    assert np.all(np.abs(desired[0]) < np.abs(target))
    np.testing.assert_allclose(desired[45], target, atol=1e-12)
    assert all(np.all(np.abs(d) <= np.abs(target) + 1e-12) for d in desired)


def test_clock_warm_start_labels_are_one_per_phase() -> None:
    config = LineFollowConfig(max_steps=100, corridor=50.0, observation=CLOCK)
    demos = collect_demonstrations("seels", config, episodes=2, noise=0.05, gamma=0.99)
    # Both episodes start at phase 0: the same observation has the same label.
    np.testing.assert_allclose(demos.observations[:100], demos.observations[100:200])
    np.testing.assert_allclose(demos.actions[:100], demos.actions[100:200])
    # One period (2 s = 40 steps) later the phase and the label repeat.
    np.testing.assert_allclose(demos.actions[10:50], demos.actions[50:90], atol=1e-9)
    with pytest.raises(ValueError, match="clock_hz"):
        collect_demonstrations("seels", clocked(config, 0.7), 1, 0.05, 0.99)
    with pytest.raises(ValueError, match="observation"):
        ObservationConfig(mode="camera")


def _exact_gait(repo: Path, hz: float):  # type: ignore[no-untyped-def]
    """The ready SEELS gait with its harmonics put exactly on n·hz (so it has a period)."""
    base = load_gait(repo / "gaits" / "seels-fourier-k4h.json")
    c = coefficients(base)
    exact = np.round(c.frequency_hz / 0.5) * hz
    moved = GaitCoefficients(c.offset, c.amplitude, exact, c.phase)
    return gait_with(base, moved, load_robot("seels"), "seels-exact", "test gait")


def test_warm_start_from_a_gait_file_labels_the_gaits_own_setpoints(repo: Path) -> None:
    gait = _exact_gait(repo, 0.625)  # not the hand-made gait's 0.5 Hz
    assert demonstration_period(load_robot("seels"), gait) == pytest.approx(1.6)
    config = LineFollowConfig(
        max_steps=70,
        corridor=50.0,
        observation=ObservationConfig(mode="clock", clock_hz=0.625),
        action_filter_hz=0.0,
    )
    demos = collect_demonstrations("seels", config, episodes=1, noise=0.0, gamma=0.99, gait=gait)
    env = LineFollowEnv("seels", config)
    t = config.policy_dt * np.arange(1, 71)
    expected = positions(coefficients(gait), t) / env.action_range
    np.testing.assert_allclose(demos.actions, np.clip(expected, -1.0, 1.0), atol=1e-12)
    # A clock whose period is not a whole number of the gait's is refused, as is a gait of
    # another robot and one with no exact period.
    with pytest.raises(ValueError, match="clock_hz"):
        collect_demonstrations("seels", clocked(config, 0.5), 1, 0.0, 0.99, gait=gait)
    with pytest.raises(ValueError, match="not for eels"):
        collect_demonstrations("eels", config, 1, 0.0, 0.99, gait=gait)
    with pytest.raises(ValueError, match="no period"):
        demonstration_period(load_robot("seels"), load_gait(repo / "gaits/seels-fourier-k4h.json"))
    # Half the clock's rate is two of the gait's periods: accepted.
    half = replace(clocked(config, 0.3125), max_steps=5)
    assert collect_demonstrations("seels", half, 1, 0.0, 0.99, gait=gait).actions.shape[0] == 5
