"""studio.gaits.mirror: the time-reversed mirror image is the gait mirrored joint by joint and
run backwards, keeps every bound, and its ramp-in turns the bend-twist body the other way (MuJoCo,
the real replay)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from onboard.heading import ChassisHeading
from shared.gaiteval import coefficients, evaluate, gait_bounds
from shared.gaitfile import load_gait
from shared.robot import load_robot
from shared.steering import wrap_angle
from studio.errors import StudioError
from studio.gaits.mirror import mirror_image, mirror_signs
from studio.sim.physics import SnakePhysics
from studio.sim.replay import replay_gait

ROOT = Path(__file__).resolve().parents[3]
GAITS = {
    "eels": ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json",
    "seels": ROOT / "studio/zoo/gaits/seels-straight-k2h-cma.json",
}


@pytest.mark.parametrize("name", sorted(GAITS))
def test_the_image_is_the_gait_mirrored_and_run_backwards(name: str) -> None:
    robot = load_robot(name)
    gait = load_gait(GAITS[name])
    image = mirror_image(gait, robot)
    c, m, s = coefficients(gait), coefficients(image), mirror_signs(robot)
    for t in np.linspace(0.0, 7.3, 41):
        phi, phi_dot = evaluate(c, -t)
        mirrored, mirrored_dot = evaluate(m, t)
        np.testing.assert_allclose(mirrored, s * phi, atol=1e-12)
        np.testing.assert_allclose(mirrored_dot, -s * phi_dot, atol=1e-11)
    assert image.certificate is None and image.steering is None
    assert (image.ramp_in, image.ramp_out, image.duration) == (
        gait.ramp_in,
        gait.ramp_out,
        gait.duration,
    )
    assert "mirror image of" in image.provenance.note
    assert image.provenance.policy_hash == gait.provenance.policy_hash


@pytest.mark.parametrize("name", sorted(GAITS))
def test_the_image_keeps_every_bound(name: str) -> None:
    robot = load_robot(name)
    gait = load_gait(GAITS[name])
    before = gait_bounds(coefficients(gait))
    after = gait_bounds(coefficients(mirror_image(gait, robot)))
    for field in ("max_abs_position", "max_abs_velocity", "max_abs_acceleration"):
        np.testing.assert_allclose(getattr(after, field), getattr(before, field), rtol=1e-9)


def test_the_signs_follow_the_joint_axes() -> None:
    eels, seels = load_robot("eels"), load_robot("seels")
    np.testing.assert_array_equal(
        mirror_signs(eels), [-1.0 if j.kind == "twist" else 1.0 for j in eels.joints]
    )
    # SEELS: pitch joints (about y) keep their sign, yaw joints (about z) flip.
    np.testing.assert_array_equal(
        mirror_signs(seels), [1.0 if j.axis[1] else -1.0 for j in seels.joints]
    )


def test_an_oblique_axis_and_another_robot_are_refused() -> None:
    eels = load_robot("eels")
    tilted = eels.joints[1].model_copy(update={"axis": (0.0, math.sqrt(0.5), math.sqrt(0.5))})
    oblique = eels.model_copy(update={"joints": (eels.joints[0], tilted, *eels.joints[2:])})
    with pytest.raises(StudioError, match="neither in the chain's vertical plane"):
        mirror_signs(oblique)
    with pytest.raises(StudioError, match="is not for seels"):
        mirror_image(load_gait(GAITS["eels"]), load_robot("seels"))


def _ramp_in_turn(gait_path: Path, mirrored: bool) -> float:
    """rad the chassis heading turns over the ramp-in, open loop, nominal model."""
    robot = load_robot("eels")
    gait = load_gait(gait_path)
    if mirrored:
        gait = mirror_image(gait, robot)
    chassis, headings = ChassisHeading(robot), []
    assert robot.imu is not None
    link = robot.imu.link

    def record(physics: SnakePhysics) -> None:
        headings.append(chassis(physics.joint_positions(), physics.link_attitudes()[link]))

    replay = replay_gait(gait, robot, duration=0.2, observer=record)
    running = int(np.flatnonzero(replay.phase == "RUNNING")[0])
    return wrap_angle(headings[running] - headings[0])


def test_the_image_s_ramp_in_turns_the_bend_twist_body_the_other_way() -> None:
    """EELS's twists settle at their offsets in the ramp-in and roll the links, which yaws the
    body (+14° in the twist half for the searched formula); the image's twists settle at
    −offset.  Measured here: +6.8° over the whole ramp-in, the image −16.9° (the physics is no
    exact mirror in time)."""
    gait_turn = math.degrees(_ramp_in_turn(GAITS["eels"], mirrored=False))
    image_turn = math.degrees(_ramp_in_turn(GAITS["eels"], mirrored=True))
    assert gait_turn > 3.0 and image_turn < -3.0
    assert gait_turn - image_turn > 15.0
