"""studio.sim.batch.PhysicsBatch: robots stepped together move as each does alone, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from shared.robot import load_robot
from studio.errors import ConfigError
from studio.sim.batch import PhysicsBatch, physics_rate
from studio.sim.physics import SnakePhysics


def _robots(count: int) -> list[SnakePhysics]:
    robot = load_robot("seels")
    return [SnakePhysics(robot, friction=0.8 + 0.1 * k, timestep=0.005) for k in range(count)]


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_hold_sweep_and_track_match_the_single_robot_calls(threads: int) -> None:
    alone, together = _robots(3), _robots(3)
    batch = PhysicsBatch(together, threads=threads)
    rng = np.random.default_rng(1)
    joints = alone[0].robot.n_joints
    previous = np.zeros((3, joints))
    for step in range(12):
        # Targets far enough apart for the envelope and the rate limit to clamp.
        desired = rng.uniform(-2.5, 2.5, (3, joints))
        if step % 3 == 0:
            diverged = batch.hold(desired, 5)
            for physics, target in zip(alone, desired, strict=True):
                physics.hold(target, 5)
        elif step % 3 == 1:
            diverged = batch.sweep(previous, desired, 5)
            for physics, start, end in zip(alone, previous, desired, strict=True):
                physics.sweep(start, end, 5)
        else:
            targets = np.linspace(previous, desired, 4, axis=1)
            diverged = batch.track(targets)
            for physics, rows in zip(alone, targets, strict=True):
                physics._guarded_cycles(rows)  # what command() does, over several cycles
        previous = desired
        assert diverged == [None, None, None]
        for one, member in zip(alone, together, strict=True):
            np.testing.assert_array_equal(member.data.qpos, one.data.qpos)
            np.testing.assert_array_equal(member.setpoint, one.setpoint)
            assert member.guard_counts == one.guard_counts
            assert member.last_tracking_error == one.last_tracking_error
    assert together[0].guard_counts.envelope > 0 and together[0].guard_counts.rate_limit > 0
    batch.close()


def test_a_diverged_robot_is_reported_and_the_others_step_on() -> None:
    members = _robots(2)
    members[1].data.qvel[:] = np.nan  # a blown-up state
    with PhysicsBatch(members, threads=2) as batch:
        diverged = batch.hold(np.zeros((2, members[0].robot.n_joints)), 2)
    assert diverged[0] is None
    assert diverged[1] is not None and "t=" in diverged[1]


def test_a_batch_refuses_robots_that_do_not_share_a_step() -> None:
    robot = load_robot("seels")
    mixed = [SnakePhysics(robot, timestep=0.005), SnakePhysics(robot, timestep=0.002)]
    with pytest.raises(ConfigError, match="share"):
        PhysicsBatch(mixed)
    with pytest.raises(ConfigError, match="threads"):
        PhysicsBatch(mixed[:1], threads=0)


def test_the_bare_rate_counts_the_steps_it_took() -> None:
    with PhysicsBatch(_robots(2), threads=2) as batch:
        rate = physics_rate(batch, steps=4, seconds=0.2)
        # at least one round of 2 robots x 4 steps, in a plausible time
        assert 8 / 0.2 / 50 < rate < 1e7
