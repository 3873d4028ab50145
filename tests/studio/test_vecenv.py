"""studio.learn.vecenv.BlockVecEnv: the same numbers as SB3's DummyVecEnv, on worker processes."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import cloudpickle
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from studio.learn.vecenv import BlockVecEnv
from studio.task import LineFollowConfig, LineFollowEnv

# Short episodes, so auto-resets happen inside the compared stretch.
CONFIG = LineFollowConfig(max_steps=7)


def _factory(seed: int) -> Callable[[], Any]:
    def build() -> Any:
        env = Monitor(LineFollowEnv("seels", CONFIG))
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
