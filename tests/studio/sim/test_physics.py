from __future__ import annotations

import mujoco
import numpy as np
import pytest

from shared.mit import MitRanges, carried, servo_gains
from shared.robot import RobotDescription, load_robot
from studio.sim.physics import DivergenceError, ModelVariant, SnakePhysics


def _at_rate(robot: RobotDescription, rate_hz: float) -> RobotDescription:
    control = robot.control.model_copy(update={"command_rate_hz": rate_hz})
    return robot.model_copy(update={"control": control})


@pytest.fixture
def physics() -> SnakePhysics:
    return SnakePhysics(load_robot("eels"))


def test_rests_straight_on_the_ground(physics: SnakePhysics) -> None:
    links = physics.link_positions()
    assert links.shape == (11, 3)
    np.testing.assert_allclose(links[:, 2], 0.08)
    np.testing.assert_allclose(np.diff(links[:, 0]), 0.4)
    assert physics.links_in_contact().all()
    np.testing.assert_allclose(physics.centre_of_mass(), links.mean(axis=0))


def test_set_points_pass_the_guards(physics: SnakePhysics) -> None:
    far = np.full(20, 10.0)
    applied = physics.command(far)
    np.testing.assert_allclose(applied, 5.0 * physics.command_dt)  # rate limit, 5 rad/s
    for _ in range(200):
        applied = physics.command(far)
    np.testing.assert_allclose(applied, physics.envelope.upper)  # then the envelope
    assert physics.guard_counts.envelope > 0
    assert physics.guard_counts.rate_limit > 0


def test_hold_equals_commanding_every_cycle() -> None:
    robot = load_robot("seels")
    a, b = SnakePhysics(robot), SnakePhysics(robot)
    rng = np.random.default_rng(0)
    for _ in range(20):
        target = rng.uniform(-1.4, 1.4, 20)
        a.hold(target, 5)
        for _ in range(5):
            b.command(target)
    np.testing.assert_allclose(a.joint_positions(), b.joint_positions(), atol=1e-9)
    assert a.guard_counts == b.guard_counts


def test_divergence_is_raised_not_hidden(physics: SnakePhysics) -> None:
    physics.data.qvel[7] = 400.0  # a joint spinning absurdly fast
    with pytest.raises(DivergenceError, match="rad/s"):
        physics.command(np.zeros(20))
    physics.reset()
    physics.data.qpos[8] = np.nan
    with pytest.raises(DivergenceError):
        physics.command(np.zeros(20))


def test_random_full_range_targets_do_not_diverge() -> None:
    # The measured reason the rate limit exists: without it this model blew up within seconds.
    physics = SnakePhysics(load_robot("eels"))
    rng = np.random.default_rng(5)
    upper = physics.envelope.upper
    for _ in range(500):  # 10 s at 50 Hz targets, 100 Hz commands
        target = rng.uniform(-upper, upper)
        physics.hold(target, 2)
    assert np.all(np.isfinite(physics.joint_positions()))


def test_the_physics_commands_at_the_robots_rate() -> None:
    physics = SnakePhysics(_at_rate(load_robot("eels"), 50.0))
    assert (physics.command_rate_hz, physics.substeps_per_command) == (50.0, 10)


def test_command_rate_must_divide_the_timestep() -> None:
    with pytest.raises(ValueError, match="whole number"):
        SnakePhysics(_at_rate(load_robot("eels"), 300.0))


@pytest.mark.parametrize("gains", [(1.0, 1.0), (0.8, 1.3)])
def test_the_rate_feedforward_servo_runs_the_mit_law(gains: tuple[float, float]) -> None:
    # τ = kp (p − q) + kd (v_des − q̇), v_des as the frame carries it, with the model's own gains.
    robot = load_robot("eels")
    variant = ModelVariant("gains", kp_scale=gains[0], kd_scale=gains[1])
    physics = SnakePhysics(robot, variant=variant, command_law="rate_feedforward")
    rng = np.random.default_rng(1)
    n = robot.n_joints
    setpoint = rng.uniform(-0.04, 0.04, n)
    previous = setpoint - rng.uniform(-0.008, 0.008, n)  # v_des within ±0.8 rad/s
    d = physics.data
    d.qvel[physics._qvel_index] = rng.uniform(-0.3, 0.3, n)
    d.ctrl[physics._actuator_index] = physics.controls(setpoint[None], previous)[0]
    mujoco.mj_forward(physics.model, d)
    kp, kd = (g * s for g, s in zip(servo_gains(robot), gains, strict=True))
    v = carried(MitRanges.for_robot(robot), "v", (setpoint - previous) / physics.command_dt)
    q, qd = d.qpos[physics._qpos_index], d.qvel[physics._qvel_index]
    want = kp * (setpoint - q) + kd * (v - qd)
    assert np.abs(want).max() > 1.0 and np.abs(want).max() < 150.0  # inside the force limits
    np.testing.assert_allclose(
        d.actuator_force[physics._actuator_index], want, rtol=1e-12, atol=1e-9
    )
    position = SnakePhysics(robot)
    np.testing.assert_array_equal(position.controls(setpoint[None], previous)[0], setpoint)
