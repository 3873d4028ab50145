"""The robot's heading (forward kinematics of the measured joints, turned to the IMU link's
attitude) is the studio's (the virtual chassis of MuJoCo's own link positions), to 1e-9 on
random poses: the two definitions of one quantity, tested to agree."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from onboard.heading import ChassisHeading
from shared.chassis import chassis_heading
from shared.robot import load_robot
from studio.sim.physics import SnakePhysics


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_imu_and_joints_give_mujocos_heading(name: str) -> None:
    robot = load_robot(name)
    assert robot.imu is not None
    heading = ChassisHeading(robot)
    rng = np.random.default_rng(5)
    physics = SnakePhysics(robot)
    for _ in range(30):
        physics.data.qpos[3:7] = rng.normal(size=4)
        physics.data.qpos[3:7] /= np.linalg.norm(physics.data.qpos[3:7])
        physics.data.qpos[physics._qpos_index] = rng.uniform(-1.5, 1.5, robot.n_joints)
        mujoco.mj_forward(physics.model, physics.data)
        want = chassis_heading(physics.link_positions())
        got = heading(physics.joint_positions(), physics.link_attitudes()[robot.imu.link])
        assert abs((got - want + np.pi) % (2 * np.pi) - np.pi) < 1e-9
