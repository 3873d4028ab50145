"""The studio loads the shared MJCF text with MuJoCo and gets exactly the described robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from shared.mit import servo_gains
from shared.mjcf import build_mjcf
from shared.robot import load_robot


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_model_matches_description(name: str) -> None:
    robot = load_robot(name)
    model = mujoco.MjModel.from_xml_string(build_mjcf(robot))
    hinges = [i for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == robot.n_joints
    assert model.nu == robot.n_joints
    assert model.opt.timestep == robot.physics.timestep
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    kp, kd = servo_gains(robot)
    assert np.all(np.abs(kp - robot.control.kp) < 0.5)  # 1000 → 1000.244: within an LSB
    for index, joint in enumerate(robot.joints):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint.name)
        assert jid >= 0, joint.name
        np.testing.assert_array_equal(model.jnt_range[jid], joint.position_limit)
        np.testing.assert_allclose(model.jnt_axis[jid], joint.axis)
        assert model.jnt_limited[jid]
        assert model.dof_armature[model.jnt_dofadr[jid]] == robot.physics.joint_armature
        assert model.dof_damping[model.jnt_dofadr[jid]] == robot.physics.joint_damping
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, joint.name)
        assert model.actuator_trnid[aid, 0] == jid
        # The gains the MIT command frame carries to the firmware (shared.mit.servo_gains).
        assert model.actuator_gainprm[aid, 0] == kp[index]
        np.testing.assert_array_equal(
            model.actuator_biasprm[aid, :3], [0.0, -kp[index], -kd[index]]
        )
        np.testing.assert_array_equal(
            model.actuator_forcerange[aid], [-joint.torque_limit, joint.torque_limit]
        )
    masses = model.body_mass[1:]
    np.testing.assert_allclose(masses, robot.links.mass)
    np.testing.assert_allclose(model.geom_friction[1:, 0], robot.physics.friction)


def test_motor_variant_drives_joints_by_torque() -> None:
    robot = load_robot("eels")
    model = mujoco.MjModel.from_xml_string(build_mjcf(robot, "motor"))
    data = mujoco.MjData(model)
    bend = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "bend_04")
    data.ctrl[bend] = 100.0
    for _ in range(50):
        mujoco.mj_step(model, data)
    qadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "bend_04")]
    assert data.qpos[qadr] > 0.01


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_lies_still_then_follows_a_wave_without_diverging(name: str) -> None:
    robot = load_robot(name)
    model = mujoco.MjModel.from_xml_string(build_mjcf(robot))
    data = mujoco.MjData(model)
    for _ in range(500):  # 1 s at rest: the chain settles on the ground, does not fly off
        mujoco.mj_step(model, data)
    assert abs(data.qpos[2] - robot.links.radius) < 0.01
    index = np.arange(robot.n_joints)
    for _ in range(2500):  # 5 s of a gentle travelling wave
        data.ctrl[:] = 0.3 * np.sin(np.pi * data.time + 0.6 * index)
        mujoco.mj_step(model, data)
        assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    assert np.all(np.isfinite(data.qpos))
    assert np.all(np.abs(data.qvel) < 50.0)
