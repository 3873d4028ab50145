"""studio.learn.vecenv.BlockVecEnv: the same numbers as SB3's DummyVecEnv, on worker processes,
each copy stepped on its own or the block as one batch."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import cloudpickle
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from studio.learn.vecenv import BlockVecEnv
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import RandomisationConfig, ShapingConfig

# Short episodes, so auto-resets happen inside the compared stretch.
CONFIG = LineFollowConfig(max_steps=7)


def _factory(
    seed: int, config: LineFollowConfig = CONFIG, monitor: bool = True
) -> Callable[[], Any]:
    def build() -> Any:
        env = LineFollowEnv("seels", config)
        if monitor:
            env = Monitor(env)
        env.reset(seed=seed)
        return env

    return build


def _run(vec: Any, steps: int) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list]:
    vec.seed(5)
    rng = np.random.default_rng(0)
    observations, rewards, dones, terminal = [vec.reset()], [], [], []
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, (vec.num_envs, *vec.action_space.shape))
        obs, reward, done, infos = vec.step(actions)
        observations.append(obs)
        rewards.append(reward)
        dones.append(done)
        terminal += [
            (i, info["terminal_observation"], info["episode"]["r"])
            for i, info in enumerate(infos)
            if "terminal_observation" in info
        ]
    vec.close()
    return observations, rewards, dones, terminal


@pytest.mark.parametrize("shares", [1, 2, 3])
def test_blocks_give_exactly_the_dummy_vec_env_numbers(shares: int) -> None:
    factories = [_factory(100 + i) for i in range(5)]
    expected = _run(DummyVecEnv(factories), 16)
    got = _run(BlockVecEnv(factories, shares=shares), 16)
    for want, have in zip(expected[:3], got[:3], strict=True):
        np.testing.assert_array_equal(np.stack(have), np.stack(want))
    assert np.stack(got[2]).any()  # episodes ended (and auto-reset) inside the run
    assert [t[0] for t in got[3]] == [t[0] for t in expected[3]]
    for (_, obs, ret), (_, want_obs, want_ret) in zip(got[3], expected[3], strict=True):
        np.testing.assert_array_equal(obs, want_obs)
        assert ret == want_ret


# Every lever the batch computes on its own: the linear hold, the filter and rate bound, the
# shaping terms, the draws of µ and start yaw, and a corridor narrow enough to end episodes.
BATCH_CONFIG = LineFollowConfig(
    max_steps=9,
    corridor=0.08,
    setpoint_hold="linear",
    action_filter_hz=1.5,
    rate_bound=True,
    shaping=ShapingConfig(
        c6_contact=0.5,
        c7_height=20.0,
        c8_roll=0.2,
        c9_torque=0.05,
        c10_tracking=1.0,
        c12_action_rate=0.5,
    ),
    randomisation=RandomisationConfig(start_yaw=True, friction_range=(0.8, 1.2)),
)


@pytest.mark.parametrize("shares", [1, 2])
def test_batched_blocks_give_the_dummy_vec_env_numbers(shares: int) -> None:
    expected = _run(DummyVecEnv([_factory(100 + i, BATCH_CONFIG) for i in range(5)]), 24)
    batched = [_factory(100 + i, BATCH_CONFIG, monitor=False) for i in range(5)]
    got = _run(VecMonitor(BlockVecEnv(batched, shares=shares, batched=True)), 24)
    # The observations are float32 casts of float64 figures that agree to ~1e-15: a cast may
    # round one ulp apart.  The physics underneath is the same to the bit (tests/studio/task).
    for want, have in zip(expected[:2], got[:2], strict=True):
        np.testing.assert_allclose(np.stack(have), np.stack(want), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(np.stack(got[2]), np.stack(expected[2]))
    assert np.stack(got[2]).any()  # episodes ended (and auto-reset) inside the run
    assert [t[0] for t in got[3]] == [t[0] for t in expected[3]]
    for (_, obs, ret), (_, want_obs, want_ret) in zip(got[3], expected[3], strict=True):
        np.testing.assert_allclose(obs, want_obs, rtol=1e-6, atol=1e-6)
        assert ret == pytest.approx(want_ret, abs=1e-4)  # VecMonitor sums float32 rewards


def test_a_batched_block_reads_and_writes_its_copies() -> None:
    vec = BlockVecEnv([_factory(i, monitor=False) for i in range(4)], shares=2, batched=True)
    try:
        vec.reset()
        vec.step(np.full((4, *vec.action_space.shape), 0.4))
        vec.step(np.full((4, *vec.action_space.shape), 0.4))
        assert vec.get_attr("_steps") == [2, 2, 2, 2]  # the batch's state, written back
        vec.set_attr("tag", "x", indices=[1, 2])
        assert vec.get_attr("tag", indices=[2]) == ["x"]
    finally:
        vec.close()


def test_attribute_calls_reach_the_right_copies() -> None:
    vec = BlockVecEnv([_factory(i) for i in range(4)], shares=2)
    try:
        assert vec.get_attr("robot", indices=[0, 3])[1].name == "seels"
        vec.set_attr("tag", "x", indices=[1, 2])
        assert [hasattr(env, "tag") for env in vec._local.envs] == [False, True]
        assert vec.get_attr("tag", indices=[2]) == ["x"]
        assert vec.env_is_wrapped(Monitor) == [True] * 4
        assert len(vec.env_method("get_episode_rewards")) == 4
    finally:
        vec.close()


def test_bad_share_count_is_refused() -> None:
    with pytest.raises(ValueError, match="shares"):
        BlockVecEnv([_factory(0)], shares=0)


class _Failing(LineFollowEnv):  # type: ignore[misc]
    def step(self, action: Any) -> Any:
        raise ArithmeticError("copy 3 broke")


def test_an_error_in_a_worker_copy_reaches_the_training_process() -> None:
    # The worker must rebuild _Failing without importing this file (pytest's own path setup).
    cloudpickle.register_pickle_by_value(sys.modules[__name__])

    def broken() -> Any:
        return Monitor(_Failing("seels", CONFIG))

    vec = BlockVecEnv([_factory(0), _factory(1), _factory(2), broken], shares=2)
    vec.reset()
    with pytest.raises(RuntimeError, match="copy 3 broke"):
        vec.step(np.zeros((4, *vec.action_space.shape)))
    vec.close()
