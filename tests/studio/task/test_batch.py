"""studio.task.batch.LineFollowBatch: the single-robot env's numbers, for a batch at once."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from studio.errors import ConfigError
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.batch import LineFollowBatch
from studio.task.config import ObservationConfig

SMOOTH_ROBUST = LineFollowConfig.from_toml("studio/configs/smooth-robust.toml", "eels")
CASES = {
    # The paper's formulation as it is: zero-order hold, no shaping.
    "paper": ("seels", LineFollowConfig(max_steps=9)),
    # Every smoothness and shaping lever, the draws and a coarse physics step.
    "smooth-robust": (
        "eels",
        replace(
            SMOOTH_ROBUST,
            max_steps=9,
            shaping=replace(SMOOTH_ROBUST.shaping, c11_clamp=0.3, c13_setpoint_acc=0.2),
        ),
    ),
    "residual": ("seels", LineFollowConfig(max_steps=9, action_mode="residual")),
    "clock": ("seels", LineFollowConfig(max_steps=9, observation=ObservationConfig(mode="clock"))),
    # A narrow corridor: episodes end by leaving it, between the truncations.
    "corridor": ("seels", LineFollowConfig(max_steps=30, corridor=0.05)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_batch_steps_as_its_copies_do_one_by_one(case: str) -> None:
    robot, config = CASES[case]
    seeds = [11, 12, 13]
    reference = [LineFollowEnv(robot, config) for _ in seeds]
    batch = LineFollowBatch([LineFollowEnv(robot, config) for _ in seeds], threads=2)
    first_obs = [env.reset(seed=s)[0] for env, s in zip(reference, seeds, strict=True)]
    for i, s in enumerate(seeds):
        obs, _ = batch.reset(i, seed=s)
        np.testing.assert_array_equal(obs, first_obs[i])
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(25):
        actions = rng.uniform(-1.2, 1.2, (len(seeds), reference[0].action_space.shape[0]))
        observations, rewards, terminated, truncated, infos = batch.step(actions)
        for i, env in enumerate(reference):
            obs, reward, ended, cut, info = env.step(actions[i])
            np.testing.assert_array_equal(
                batch.physics.qpos[i], env.physics.data.qpos
            )  # the physics to the bit
            assert rewards[i] == pytest.approx(reward, abs=1e-12)
            for key in ("p", "d", "psi", "distance", "time"):
                assert infos[i][key] == pytest.approx(info[key], abs=1e-12), key
            for name, value in info["reward_terms"].items():
                assert infos[i]["reward_terms"][name] == pytest.approx(value, abs=1e-12), name
            assert infos[i]["reward_terms"].keys() == info["reward_terms"].keys()
            assert (infos[i]["guard_clamps"], infos[i]["step"]) == (
                info["guard_clamps"],
                info["step"],
            )
            np.testing.assert_allclose(observations[i], obs, rtol=0, atol=2e-6)
            assert (bool(terminated[i]), bool(truncated[i])) == (ended, cut)
            if ended or cut:
                ends += 1
                batch.reset(i)
                env.reset()
    assert ends > 0  # resets happened inside the compared stretch
    batch.close()


def test_sync_writes_the_batch_state_back_into_a_copy() -> None:
    config = LineFollowConfig(max_steps=50)
    env, twin = LineFollowEnv("seels", config), LineFollowEnv("seels", config)
    batch = LineFollowBatch([env], threads=1)
    batch.reset(0, seed=4)
    twin.reset(seed=4)
    action = np.full(env.action_space.shape, 0.3)
    for _ in range(3):
        batch.step(action[None])
        twin.step(action)
    batch.sync(0)
    assert env._steps == twin._steps == 3
    assert env._p == pytest.approx(twin._p, abs=1e-12)
    np.testing.assert_allclose(env._previous_desired, twin._previous_desired, atol=1e-15)
    # stepped on from the synced copy, the copy itself carries on as its twin does
    np.testing.assert_allclose(env.step(action)[0], twin.step(action)[0], atol=2e-6)


def test_a_batch_refuses_mixed_configs_and_steps_before_reset() -> None:
    mixed = [LineFollowEnv("seels"), LineFollowEnv("seels", LineFollowConfig(max_steps=3))]
    with pytest.raises(ConfigError, match="share one robot"):
        LineFollowBatch(mixed)
    batch = LineFollowBatch([LineFollowEnv("seels")], threads=1)
    with pytest.raises(RuntimeError, match="reset every env"):
        batch.step(np.zeros((1, batch.envs[0].action_space.shape[0])))
    batch.close()
