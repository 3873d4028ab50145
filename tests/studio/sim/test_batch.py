"""studio.sim.batch.PhysicsBatch: robots stepped together in one native call move as each does
alone, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from shared.robot import load_robot
from studio.errors import ConfigError
from studio.sim.batch import PhysicsBatch
from studio.sim.physics import DivergenceError, SnakePhysics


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
        for i, one in enumerate(alone):
            np.testing.assert_array_equal(batch.qpos[i], one.data.qpos)
            np.testing.assert_array_equal(batch.qvel[i], one.data.qvel)
            np.testing.assert_array_equal(batch.joint_positions()[i], one.joint_positions())
            np.testing.assert_array_equal(batch.joint_velocities()[i], one.joint_velocities())
            np.testing.assert_array_equal(batch.link_positions()[i], one.link_positions())
            np.testing.assert_array_equal(batch.joint_torques()[i], one.joint_torques())
            np.testing.assert_array_equal(batch.links_in_contact()[i], one.links_in_contact())
            assert batch.time[i] == one.time
            np.testing.assert_array_equal(batch.setpoint[i], one.setpoint)
            assert batch.envelope_clamps[i] == one.guard_counts.envelope
            assert batch.rate_clamps[i] == one.guard_counts.rate_limit
            assert batch.last_tracking_error[i] == one.last_tracking_error
            np.testing.assert_array_equal(batch.tracking_streak[i], one._tracking_streak)
            assert batch.tracking_fault[i] == one.tracking_fault
    assert batch.envelope_clamps[0] > 0 and batch.rate_clamps[0] > 0
    assert batch.links_in_contact().any()  # the contact comparison compared touches
    assert batch.tracking_streak.any()  # the streaks compared were carried, not all zero
    # Handed back, a robot's own data is as its twin's, derived fields and contacts included,
    # and it steps on alone as its twin does.
    batch.store(1)
    for name in ("qpos", "qvel", "qacc_warmstart", "site_xpos", "actuator_force"):
        np.testing.assert_array_equal(getattr(together[1].data, name), getattr(alone[1].data, name))
    np.testing.assert_array_equal(together[1].links_in_contact(), alone[1].links_in_contact())
    assert together[1].guard_counts == alone[1].guard_counts
    assert together[1].tracking_fault == alone[1].tracking_fault
    np.testing.assert_array_equal(together[1].setpoint, alone[1].setpoint)
    together[1].hold(np.full(joints, 0.2), 5)
    alone[1].hold(np.full(joints, 0.2), 5)
    np.testing.assert_array_equal(together[1].data.qpos, alone[1].data.qpos)
    batch.close()


def test_a_robot_reset_on_its_own_is_taken_back_with_its_new_friction() -> None:
    alone, together = _robots(2), _robots(2)
    joints = alone[0].robot.n_joints
    with PhysicsBatch(together, threads=2) as batch:
        for physics_list in (alone, together):
            physics_list[0].model.geom_friction[:, 0] = 0.55
            physics_list[0].reset(yaw=0.4)
        batch.load(0)
        for _ in range(4):
            batch.hold(np.full((2, joints), 0.6), 5)
            for physics in alone:
                physics.hold(np.full(joints, 0.6), 5)
        for i, one in enumerate(alone):
            np.testing.assert_array_equal(batch.qpos[i], one.data.qpos)


def test_the_touch_sensors_are_the_contact_list() -> None:
    robot = load_robot("eels")
    physics = SnakePhysics(robot, timestep=0.005)
    touches = physics.model.nsensordata - (3 * robot.links.count + robot.n_joints)
    assert touches == robot.links.count
    rng = np.random.default_rng(5)
    seen = 0
    for _ in range(40):
        physics.hold(rng.uniform(-0.8, 0.8, robot.n_joints), 5)
        sensed = physics.data.sensordata[-robot.links.count :] > 0
        np.testing.assert_array_equal(sensed, physics.links_in_contact())
        seen += int(sensed.sum())
    assert 0 < seen < 40 * robot.links.count  # some links touched, not all always


def test_a_diverged_robot_is_reported_and_the_others_step_on() -> None:
    members = _robots(2)
    members[1].data.qvel[:] = np.nan  # a blown-up state
    with PhysicsBatch(members, threads=2) as batch:  # taken in as it is
        diverged = batch.hold(np.zeros((2, members[0].robot.n_joints)), 2)
    assert diverged[0] is None
    alone = _robots(2)[1]
    alone.data.qvel[:] = np.nan
    with pytest.raises(DivergenceError) as raised:
        alone.hold(np.zeros(alone.robot.n_joints), 2)
    assert diverged[1] == str(raised.value)  # the same reason, at the same time


def test_a_batch_refuses_robots_that_do_not_share_a_step() -> None:
    robot = load_robot("seels")
    mixed = [SnakePhysics(robot, timestep=0.005), SnakePhysics(robot, timestep=0.002)]
    with pytest.raises(ConfigError, match="share"):
        PhysicsBatch(mixed)
    with pytest.raises(ConfigError, match="threads"):
        PhysicsBatch(mixed[:1], threads=0)


def test_the_tracking_watch_latches_as_each_robot_latches_alone() -> None:
    robot = load_robot("seels")

    def tight(limit: float) -> SnakePhysics:
        return SnakePhysics(robot, timestep=0.005, tracking_limit=limit, tracking_cycles=3)

    limits = [0.02, 0.05, 10.0]  # rad: two that fault at different times, one that never does
    alone, together = [tight(x) for x in limits], [tight(x) for x in limits]
    joints = robot.n_joints
    faulted_at: list[list[int]] = [[], [], []]
    with PhysicsBatch(together, threads=2) as batch:
        for step in range(10):
            target = np.full((3, joints), 0.1 * step)
            batch.hold(target, 2)
            for i, one in enumerate(alone):
                one.hold(target[i], 2)
                assert batch.tracking_fault[i] == one.tracking_fault
                np.testing.assert_array_equal(batch.tracking_streak[i], one._tracking_streak)
                if one.tracking_fault:
                    faulted_at[i].append(step)
    assert faulted_at[0] and faulted_at[1] and not faulted_at[2]
    assert faulted_at[0][0] <= faulted_at[1][0]  # the tighter limit no later
