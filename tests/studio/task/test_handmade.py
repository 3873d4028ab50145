"""Regression tests of the model: known open-loop sidewinders keep their speed and direction.

Measured on this model (30 s, µ = 1, 100 Hz commands through the onboard guards): SEELS
serpentoid 0.54 m/s at 85° to the body axis; EELS universal-joint emulation 0.75 m/s at 87°.
The bands catch a model change that breaks locomotion, not a percent of drift.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.gaiteval import coefficients, positions
from shared.gaitfile import dump_gait, parse_gait
from shared.robot import load_robot
from studio.task.handmade import (
    SidewindingWave,
    run_open_loop,
    serpentoid_sidewinding,
    serpentoid_sidewinding_gait,
    universal_joint_sidewinding,
)
from studio.task.metrics import average_speed, travel_angle_deg

WARM_UP = 200  # samples (2 s) of start-up before speeds are measured


@pytest.mark.parametrize(
    ("robot_name", "builder", "speed_band"),
    [
        ("seels", serpentoid_sidewinding, (0.45, 0.65)),
        ("eels", universal_joint_sidewinding, (0.60, 0.90)),
    ],
)
def test_open_loop_sidewinding_speed_and_direction(robot_name, builder, speed_band) -> None:  # type: ignore[no-untyped-def]
    robot = load_robot(robot_name)
    run = run_open_loop(robot, builder(robot), duration=30.0)
    speed = average_speed(run.centre_of_mass, run.time, WARM_UP)
    angle = travel_angle_deg(run.centre_of_mass, run.chassis_axes, WARM_UP)
    assert speed_band[0] <= speed <= speed_band[1], f"{robot_name}: {speed:.3f} m/s"
    assert 75.0 <= angle <= 90.0, f"{robot_name}: travels at {angle:.1f}° to its body"
    twist = [i for i, j in enumerate(robot.joints) if j.kind == "twist"]
    if twist:
        assert np.abs(run.joint_positions[:, twist]).max() < 2 * math.pi - 0.3


def test_seels_gait_is_a_valid_serpentoid_file_with_the_intended_waves() -> None:
    robot = load_robot("seels")
    gait = serpentoid_sidewinding_gait(robot)
    assert parse_gait(dump_gait(gait)) == gait
    t = np.linspace(0, 4, 41)
    angles = positions(coefficients(gait), t)
    pitch, yaw = SidewindingWave().pitch_yaw(t, 10)
    np.testing.assert_allclose(angles[:, 0::2], pitch, atol=1e-12)
    np.testing.assert_allclose(angles[:, 1::2], yaw, atol=1e-12)


def test_universal_joints_bend_in_the_wave_direction_without_windup() -> None:
    robot = load_robot("eels")
    t = np.arange(0, 60, 0.01)
    setpoints = universal_joint_sidewinding(robot)(t)
    pitch, yaw = SidewindingWave().pitch_yaw(t, 10)
    np.testing.assert_allclose(setpoints[:, 1::2], np.hypot(pitch, yaw), atol=1e-3)
    assert np.abs(setpoints[:, 0::2]).max() < math.pi  # bounded over 30 periods
    assert np.all(setpoints[:, 0] == 0.0)
    rates = np.abs(np.diff(setpoints, axis=0)) / 0.01
    assert rates.max() < robot.velocity_limits().min()


def test_builders_refuse_the_wrong_kinematics() -> None:
    with pytest.raises(ValueError, match="twist joints"):
        serpentoid_sidewinding_gait(load_robot("eels"))
    with pytest.raises(ValueError, match="not a twist-then-bend"):
        universal_joint_sidewinding(load_robot("seels"))
