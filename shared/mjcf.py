"""Robot description → MuJoCo MJCF text: one robot, one model, for the studio and firmware_sim.

A pure function of the description (no mujoco import here); both sides load the same text.  The
chain is a nested body tree: ``link_00`` (the head) floats on a free joint, link ``k + 1`` is the
child of link ``k`` at its tip, and the joints of assembly ``k`` sit in link ``k + 1`` at that
point in file order, so an EELS twist turns the bend axis that follows it.  Links are capsules
along +x with the description's radius and mass; the ground is a plane; friction is isotropic
(``condim=3``, the description's µ on every geom); no wheels, skates or anisotropy.

Actuators: with ``actuator="position"`` (the studio) each joint gets a MuJoCo position servo
``τ = kp (ctrl − q) − kd q̇`` clamped to the joint's torque limit, kp and kd as the MIT command
frame carries them to the firmware (``shared.mit.servo_gains``: 12 bits each); with
``actuator="motor"`` (firmware_sim) a torque actuator affine in its joint's state,
``τ = ctrl + b₁ q + b₂ q̇`` clamped to the same limit: with ``b₁ = b₂ = 0`` (as built) a plain
torque motor, and with the firmware's law written into them each step (``b₁ = −kp``,
``b₂ = −kd``, ``ctrl = kp p_des + kd v_des + t_ff``: ``firmware_sim.torque``) the position
servo's own force, whose damping the integrator then treats as it treats the servo's.
Names: joints and actuators carry the description's joint names; bodies ``link_NN``; geoms
``link_NN_geom``.
"""

from __future__ import annotations

from typing import Literal
from xml.sax.saxutils import quoteattr

import numpy as np

from shared.mit import MitRanges, servo_gains
from shared.robot import RobotDescription

ActuatorKind = Literal["position", "motor"]


def _vec(values: tuple[float, ...] | list[float]) -> str:
    return " ".join(repr(float(v)) for v in values)


def build_mjcf(robot: RobotDescription, actuator: ActuatorKind = "position") -> str:
    """MJCF XML text of ``robot`` lying straight along +x on the ground plane, at rest.

    Raises ValueError for an unknown actuator kind.
    """
    if actuator not in ("position", "motor"):
        raise ValueError(f"actuator must be 'position' or 'motor', got {actuator!r}")
    links, physics = robot.links, robot.physics
    length, radius = links.length, links.radius
    friction = f"{physics.friction!r} 0.005 0.0001"
    out: list[str] = [
        f"<mujoco model={quoteattr(robot.name)}>",
        "  <compiler angle='radian' autolimits='true'/>",
        f"  <option timestep='{physics.timestep!r}' integrator='{physics.integrator}' "
        f"gravity='{_vec(physics.gravity)}'/>",
        "  <default>",
        f"    <geom condim='3' friction='{friction}'/>",
        f"    <joint armature='{physics.joint_armature!r}' damping='{physics.joint_damping!r}'/>",
        "  </default>",
        "  <asset>",
        "    <texture name='grid' type='2d' builtin='checker' width='512' height='512' "
        "rgb1='.2 .3 .4' rgb2='.1 .2 .3'/>",
        "    <material name='grid' texture='grid' texrepeat='1 1' texuniform='true'/>",
        "  </asset>",
        "  <worldbody>",
        "    <light pos='0 0 6' dir='0 0 -1' directional='true'/>",
        "    <geom name='ground' type='plane' size='0 0 0.05' material='grid'/>",
    ]
    joints_by_assembly: dict[int, list[int]] = {}
    for index, joint in enumerate(robot.joints):
        joints_by_assembly.setdefault(joint.assembly, []).append(index)

    indent = "    "
    for link in range(links.count):
        position = f"0 0 {radius!r}" if link == 0 else f"{length!r} 0 0"
        out.append(f"{indent}<body name='link_{link:02d}' pos='{position}'>")
        indent += "  "
        if link == 0:
            out.append(f"{indent}<freejoint name='base'/>")
        for index in joints_by_assembly.get(link - 1, []):
            joint = robot.joints[index]
            lower, upper = joint.position_limit
            out.append(
                f"{indent}<joint name='{joint.name}' type='hinge' pos='0 0 0' "
                f"axis='{_vec(joint.axis)}' range='{lower!r} {upper!r}' "
                f"actuatorfrcrange='{-joint.torque_limit!r} {joint.torque_limit!r}'/>"
            )
        out.append(
            f"{indent}<geom name='link_{link:02d}_geom' type='capsule' "
            f"fromto='0 0 0 {length!r} 0 0' size='{radius!r}' mass='{links.mass!r}'/>"
        )
        out.append(f"{indent}<site name='link_{link:02d}_centre' pos='{length / 2!r} 0 0'/>")
    for _ in range(links.count):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    out.append("  </worldbody>")
    out.append("  <actuator>")
    # The position servo runs the firmware's law with the gains the bus carries (quantised).
    kp, kd = servo_gains(robot)
    v_low, v_high = MitRanges.for_robot(robot).v
    v_max = np.broadcast_to(np.maximum(np.abs(v_low), np.abs(v_high)), kp.shape)
    for index, joint in enumerate(robot.joints):
        limit = joint.torque_limit
        if actuator == "position":
            # The rate feed-forward law sends ctrl = p + (kd / kp)·v_des (``shared.command_law``),
            # so the range is the joint's widened by the most any v_des the frame carries adds.
            reach = float(kd[index] / kp[index] * v_max[index])
            lower, upper = joint.position_limit[0] - reach, joint.position_limit[1] + reach
            out.append(
                f"    <position name='{joint.name}' joint='{joint.name}' "
                f"kp='{float(kp[index])!r}' kv='{float(kd[index])!r}' "
                f"ctrlrange='{lower!r} {upper!r}' forcerange='{-limit!r} {limit!r}'/>"
            )
        else:
            out.append(
                f"    <general name='{joint.name}' joint='{joint.name}' gainprm='1' "
                f"biastype='affine' biasprm='0 0 0' ctrllimited='false' "
                f"forcerange='{-limit!r} {limit!r}'/>"
            )
    out.append("  </actuator>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"
