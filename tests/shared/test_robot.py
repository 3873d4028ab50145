from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shared.errors import RobotDescriptionError
from shared.robot import (
    ROBOTS_DIR,
    bundled_robots,
    describe,
    description_hash,
    load_robot,
    parse_robot,
)


def test_bundled_robots_are_eels_and_seels() -> None:
    assert bundled_robots() == ("eels", "seels")


def test_eels_is_twist_then_bend_with_full_turn_stops() -> None:
    robot = load_robot("eels")
    assert robot.n_joints == 20
    assert robot.links.count == 11
    assert [j.kind for j in robot.joints] == ["twist", "bend"] * 10
    assert [j.assembly for j in robot.joints] == [k for k in range(10) for _ in range(2)]
    twist = robot.joints[0]
    assert twist.axis == (1.0, 0.0, 0.0)
    assert twist.position_limit == (-2 * math.pi, 2 * math.pi)
    assert robot.joints[1].position_limit == (-1.5, 1.5)
    assert robot.can_ids() == tuple(range(1, 21))
    assert robot.host_can_id == 0


def test_seels_is_pitch_then_yaw() -> None:
    robot = load_robot("seels")
    assert [j.kind for j in robot.joints] == ["bend"] * 20
    assert robot.joints[0].axis == (0.0, 1.0, 0.0)
    assert robot.joints[1].axis == (0.0, 0.0, 1.0)
    assert all(j.position_limit == (-1.5, 1.5) for j in robot.joints)


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_measured_defaults(name: str) -> None:
    robot = load_robot(name)
    assert (robot.links.length, robot.links.radius, robot.links.mass) == (0.4, 0.08, 10.0)
    assert (robot.control.kp, robot.control.kd) == (1000.0, 50.0)
    assert np.all(robot.torque_limits() == 150.0)
    assert np.all(robot.velocity_limits() == 5.0)
    assert robot.physics.joint_armature == 0.1
    assert robot.physics.joint_damping == 1.0
    assert robot.physics.friction == 1.0
    model = robot.actuator_of(0)
    assert (model.p_min, model.p_max, model.v_min, model.v_max) == (-12.5, 12.5, -65.0, 65.0)
    assert (model.kp_max, model.kd_max, model.t_min, model.t_max) == (2000.0, 100.0, -200.0, 200.0)


def test_safe_limits_keep_twist_inside_a_full_turn() -> None:
    robot = load_robot("eels")
    lower, upper = robot.safe_position_limits()
    bound = 2 * math.pi - robot.safety.twist_margin
    assert upper[0] == pytest.approx(min(bound, 2 * math.pi - robot.safety.position_margin))
    assert lower[0] == -upper[0]
    assert upper[1] == pytest.approx(1.5 - robot.safety.position_margin)
    assert np.all(upper < robot.position_limits()[1])


def test_load_by_path_equals_load_by_name(tmp_path: Path) -> None:
    copy = tmp_path / "mine.toml"
    copy.write_text((ROBOTS_DIR / "eels.toml").read_text())
    assert load_robot(copy) == load_robot("eels")
    assert load_robot(str(copy)) == load_robot("eels")


def test_hash_ignores_comments_and_number_spelling_but_not_values() -> None:
    text = (ROBOTS_DIR / "eels.toml").read_text()
    base = description_hash(parse_robot(text))
    assert base.startswith("sha256:") and len(base) == 7 + 64
    respelled = text.replace("mass = 10.0", "mass = 10   # a new comment")
    assert description_hash(parse_robot(respelled)) == base
    changed = text.replace("mass = 10.0", "mass = 10.5")
    assert description_hash(parse_robot(changed)) != base
    assert description_hash(load_robot("seels")) != base


def test_hash_is_pinned() -> None:
    # A deliberate change to a bundled description must update this pin (and invalidates every
    # gait certified for the old one): the hash is part of the contract.
    assert description_hash(load_robot("eels")) == (
        "sha256:e1dd33893eb6767abbd5a6f3ab014441e24bae3550d3a8cd572a98097aa91475"
    )


def _edit(old: str, new: str, count: int = 1) -> str:
    text = (ROBOTS_DIR / "eels.toml").read_text()
    assert old in text
    return text.replace(old, new, count)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("mass = 10.0", "mass = -1.0", "links.mass"),
        ("mass = 10.0", "mass = nan", "links.mass"),
        ("count = 11", "count = 12", "assemblies"),
        ("can_id = 2\n", "can_id = 1\n", "CAN IDs repeat"),
        ("can_id = 2\n", "can_id = 256\n", "CAN ID 256 .0x100. is over 255: an MIT actuator"),
        ('name = "bend_00"', 'name = "twist_00"', "joint names repeat"),
        ("axis = [1.0, 0.0, 0.0]", "axis = [0.0, 1.0, 0.0]", "twist joint"),
        ("axis = [0.0, 1.0, 0.0]", "axis = [1.0, 0.0, 0.0]", "perpendicular"),
        ("axis = [0.0, 1.0, 0.0]", "axis = [0.0, 2.0, 0.0]", "unit vector"),
        ("kp = 1000.0", "kp = 5000.0", "KP range"),
        ("torque_limit = 150.0", "torque_limit = 250.0", "MIT T range"),
        ('actuator = "qdd200"', 'actuator = "nosuch"', "unknown actuator"),
        ("host_can_id = 0", "host_can_id = 3", "host_can_id"),
        ("p_min = -12.5", "p_min = 13.0", "p_min"),
        ('integrator = "implicitfast"', 'integrator = "leapfrog"', "physics.integrator"),
        ("[safety]", "[safety]\nsurprise = 1", "safety.surprise"),
        ("schema_version = 1", "schema_version = 2", "schema_version"),
    ],
)
def test_invalid_descriptions_are_refused_naming_the_field(
    old: str, new: str, message: str
) -> None:
    with pytest.raises(RobotDescriptionError, match=message) as caught:
        parse_robot(_edit(old, new), source="edited.toml")
    assert str(caught.value).startswith("edited.toml: ")


def test_joints_out_of_chain_order_are_refused() -> None:
    text = _edit("assembly = 0\n", "assembly = 5\n")
    with pytest.raises(RobotDescriptionError, match="chain order"):
        parse_robot(text)


def test_unknown_name_and_bad_toml_are_clear(tmp_path: Path) -> None:
    with pytest.raises(RobotDescriptionError, match="bundled robots are eels, seels"):
        load_robot("eel")
    with pytest.raises(RobotDescriptionError, match="cannot read"):
        load_robot(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(RobotDescriptionError, match="not valid TOML"):
        load_robot(bad)


def test_description_is_frozen() -> None:
    robot = load_robot("eels")
    with pytest.raises(ValueError, match="frozen"):
        robot.links.mass = 1.0  # type: ignore[misc]


def test_a_new_chain_is_a_new_toml_file() -> None:
    # Kinematic invariance: nothing assumes 20 joints.  A 2-link chain with one assembly loads.
    text = (ROBOTS_DIR / "seels.toml").read_text()
    head, _, joints = text.partition("[[joints]]")
    first_two = "[[joints]]" + "[[joints]]".join(joints.split("[[joints]]")[:2])
    head = head.replace("count = 11", "count = 2").replace("link = 5 ", "link = 0 ")
    robot = parse_robot(head + first_two)
    assert robot.joint_names == ("pitch_00", "yaw_00")
    assert robot.position_limits()[0].shape == (2,)


def test_describe_lists_every_joint() -> None:
    robot = load_robot("eels")
    table = describe(robot)
    assert description_hash(robot) in table
    for joint in robot.joints:
        assert joint.name in table


@pytest.mark.parametrize(
    "argv",
    [
        ["snakegait-onboard", "robot", "{path}"],
        ["snakegait-fwsim", "--robot", "{path}", "--interface", "virtual", "--channel", "x"],
    ],
)
def test_every_cli_refuses_a_node_id_over_one_byte_with_exit_2(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # (the studio's CLI refuses it too: tests/studio/cli/test_app.py; it needs the studio extra)
    from firmware_sim.cli import main as fwsim  # noqa: PLC0415
    from onboard.cli import main as onboard  # noqa: PLC0415

    path = tmp_path / "wide.toml"
    path.write_text(_edit("can_id = 2\n", "can_id = 300\n"))
    main = {"snakegait-onboard": onboard, "snakegait-fwsim": fwsim}
    code = main[argv[0]]([a.format(path=path) for a in argv[1:]])
    assert code == 2
    err = capsys.readouterr().err
    assert "CAN ID 300" in err and "one byte" in err
    assert err.count("\n") == 1


def test_the_command_laws_limits_are_in_the_description_and_its_hash() -> None:
    robot = load_robot("eels")
    safety = robot.safety
    assert safety.tracking_error_limit == 0.5 and safety.tracking_error_cycles == 10
    assert robot.twist_bound() == pytest.approx(2 * math.pi - safety.twist_margin)
    limits = robot.twist_limits()
    np.testing.assert_array_equal(np.isfinite(limits), robot.twist_mask())
    assert np.all(limits[robot.twist_mask()] == robot.twist_bound())
    # Changing a limit the executor faults on changes what every certificate was proved for.
    looser = robot.model_copy(
        update={"safety": safety.model_copy(update={"tracking_error_limit": 0.6})}
    )
    assert description_hash(looser) != description_hash(robot)
    text = (ROBOTS_DIR / "eels.toml").read_text()
    for bad in ("tracking_error_limit = 0.0", "tracking_error_cycles = 0"):
        key = bad.split(" = ")[0]
        line = next(line for line in text.splitlines() if line.startswith(key))
        with pytest.raises(RobotDescriptionError, match=key):
            parse_robot(text.replace(line, bad))
