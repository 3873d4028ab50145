from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.robot import load_robot
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.handmade import serpentoid_sidewinding
from studio.task.rollout import (
    file_hash,
    load_rollout,
    record_rollout,
    rollout_report,
    save_rollout,
)


def _handmade_policy(env: LineFollowEnv):  # type: ignore[no-untyped-def]
    setpoints = serpentoid_sidewinding(load_robot("seels"))
    clock = [0.0]

    def policy(obs: np.ndarray) -> np.ndarray:
        clock[0] += env.config.policy_dt
        return setpoints(np.array([clock[0]]))[0] / env.action_range

    return policy


def test_rollout_records_every_field_and_round_trips(tmp_path: Path) -> None:
    env = LineFollowEnv("seels", LineFollowConfig(max_steps=80))
    rollout = record_rollout(env, _handmade_policy(env), seed=0, policy_hash=None)
    assert rollout.steps == 80
    assert rollout.meta["end"] == "truncated"
    assert rollout.position.shape == (80, 20)
    assert rollout.setpoint.shape == (80 * 5, 20)
    assert rollout.chassis_axes.shape == (80, 3, 3)
    assert rollout.link_contacts.dtype == bool
    assert list(rollout.reward_term_names) == ["progress", "safety", "action", "heading"]
    np.testing.assert_allclose(rollout.reward, rollout.reward_terms.sum(axis=1))
    np.testing.assert_allclose(rollout.time, 0.05 * np.arange(1, 81))
    path = tmp_path / "r.npz"
    digest = save_rollout(rollout, path)
    assert digest == file_hash(path)
    loaded = load_rollout(path)
    for name in ("position", "setpoint", "chassis_axes", "reward_terms", "joint_names"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(rollout, name))
    assert loaded.meta == rollout.meta
    assert loaded.meta["robot"] == "seels"


def test_rollout_is_deterministic() -> None:
    env = LineFollowEnv("seels", LineFollowConfig(max_steps=40))
    first = record_rollout(env, _handmade_policy(env), seed=2)
    second = record_rollout(env, _handmade_policy(env), seed=2)
    np.testing.assert_array_equal(first.position, second.position)


def test_report_of_a_recorded_open_loop_sidewinder() -> None:
    env = LineFollowEnv("seels", LineFollowConfig(max_steps=300))
    report = rollout_report(record_rollout(env, _handmade_policy(env), seed=0), [])
    assert report.passes, report.failures
    assert report.counting_speed > 0.2


def test_not_a_rollout_file(tmp_path: Path) -> None:
    path = tmp_path / "x.npz"
    np.savez(path, time=np.zeros(3))
    with pytest.raises(ValueError, match="missing action"):
        load_rollout(path)
