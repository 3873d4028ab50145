"""shared.kinematics against MuJoCo's own link positions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from shared.kinematics import chain_points, link_centres
from shared.robot import load_robot
from studio.sim.physics import SnakePhysics


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_forward_kinematics_matches_mujoco(name: str) -> None:
    robot = load_robot(name)
    physics = SnakePhysics(robot)
    rng = np.random.default_rng(3)
    for _ in range(40):  # drive to a random, bent and twisted pose
        physics.command(rng.uniform(-0.6, 0.6, robot.n_joints))
    # mj_step leaves the site positions of the state before its last integration: refresh them.
    mujoco.mj_forward(physics.model, physics.data)
    points = chain_points(robot, physics.joint_positions()[None], physics.base_pose()[None])
    np.testing.assert_allclose(link_centres(points)[0], physics.link_positions(), atol=1e-9)


def test_without_a_base_pose_the_head_starts_at_the_origin() -> None:
    robot = load_robot("seels")
    points = chain_points(robot, np.zeros((2, robot.n_joints)), np.full((2, 7), np.nan))
    assert points.shape == (2, robot.links.count + 1, 3)
    np.testing.assert_allclose(
        points[0, :, 0], robot.links.length * np.arange(robot.links.count + 1)
    )
    np.testing.assert_allclose(points[:, :, 1:], 0.0)
