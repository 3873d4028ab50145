"""The MJCF builder is pure text: check its structure without importing mujoco."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from shared.mit import MitRanges, decode_commands, encode_commands
from shared.mjcf import build_mjcf
from shared.robot import load_robot


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_structure_follows_the_description(name: str) -> None:
    robot = load_robot(name)
    root = ET.fromstring(build_mjcf(robot))
    bodies = root.findall(".//body")
    assert [b.get("name") for b in bodies] == [f"link_{k:02d}" for k in range(robot.links.count)]
    joints = root.findall(".//body/joint")
    assert [j.get("name") for j in joints] == list(robot.joint_names)
    for element, joint in zip(joints, robot.joints, strict=True):
        assert element.get("axis") == " ".join(repr(float(c)) for c in joint.axis)
        lower, upper = (float(x) for x in element.get("range", "").split())
        assert (lower, upper) == joint.position_limit
    # joints of assembly k live in link k + 1, in file order
    for body_index, body in enumerate(bodies[1:]):
        names = [j.get("name") for j in body.findall("joint")]
        assert names == [j.name for j in robot.joints if j.assembly == body_index]
    actuators = root.find("actuator")
    assert actuators is not None
    assert [a.get("joint") for a in actuators] == list(robot.joint_names)
    assert all(a.tag == "position" for a in actuators)
    ground = root.find(".//geom[@name='ground']")
    assert ground is not None and ground.get("type") == "plane"


def test_no_anisotropy_and_no_wheels() -> None:
    text = build_mjcf(load_robot("eels"))
    root = ET.fromstring(text)
    geom_default = root.find("default/geom")
    assert geom_default is not None
    assert geom_default.get("condim") == "3"
    assert geom_default.get("friction", "").split()[0] == "1.0"
    worldbody = root.find("worldbody")
    assert worldbody is not None
    assert {g.get("type") for g in worldbody.iter("geom")} == {"plane", "capsule"}
    assert "wheel" not in text


def test_motor_variant_and_bad_kind() -> None:
    robot = load_robot("seels")
    root = ET.fromstring(build_mjcf(robot, "motor"))
    actuators = root.find("actuator")
    assert actuators is not None
    assert {a.tag for a in actuators} == {"general"}  # a torque motor until a law is written in
    assert {(a.get("biastype"), a.get("biasprm"), a.get("gainprm")) for a in actuators} == {
        ("affine", "0 0 0", "1")
    }
    with pytest.raises(ValueError, match="actuator must be"):
        build_mjcf(robot, "velocity")  # type: ignore[arg-type]


def test_text_is_deterministic() -> None:
    assert build_mjcf(load_robot("eels")) == build_mjcf(load_robot("eels"))


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_the_servos_run_the_gains_the_command_frame_carries(name: str) -> None:
    """The position servos' kp and kd are what the firmware decodes from an MIT command frame
    of the description's gains (the studio's replay then runs the bus's law), not the gains
    as written: EELS's kp 1000 is not a 12-bit code of its 0–2000 range."""
    robot = load_robot(name)
    ranges = MitRanges.for_robot(robot)
    n = robot.n_joints
    frames = encode_commands(
        np.zeros(n),
        np.zeros(n),
        np.full(n, robot.control.kp),
        np.full(n, robot.control.kd),
        np.zeros(n),
        ranges,
    )
    sent = decode_commands(frames, ranges)
    actuators = ET.fromstring(build_mjcf(robot)).find("actuator")
    assert actuators is not None
    kp = np.array([float(a.get("kp", "nan")) for a in actuators])
    kd = np.array([float(a.get("kv", "nan")) for a in actuators])
    np.testing.assert_array_equal(kp, sent.kp)
    np.testing.assert_array_equal(kd, sent.kd)
    assert np.all(np.abs(kp - robot.control.kp) <= ranges.lsb("kp") / 2)
