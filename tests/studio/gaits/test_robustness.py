from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from shared.gaitfile import GaitFile
from shared.mit import servo_gains
from shared.robot import load_robot
from studio.gaits.robustness import (
    STANDARD_VARIANTS,
    VariantResult,
    body_heading,
    format_results,
    heading_change,
    replay_variant,
    replay_variants,
    rolling_share,
    worst_case,
    wrap_angle,
)
from studio.sim.physics import CapsuleKind, ModelVariant, SnakePhysics
from studio.sim.replay import line_coordinates, replay_gait

GAITS = Path(__file__).resolve().parents[3] / "gaits"
SHORT = 3.0  # s of gait per replay: enough for the variants to differ


@pytest.fixture(scope="module")
def eels_gait() -> GaitFile:
    return GaitFile.model_validate_json((GAITS / "eels-fourier-k4h.json").read_text())


def _link_geoms(physics: SnakePhysics) -> list[int]:
    geom = mujoco.mjtObj.mjOBJ_GEOM
    count = physics.robot.links.count
    return [mujoco.mj_name2id(physics.model, geom, f"link_{k:02d}_geom") for k in range(count)]


def test_nominal_variant_reproduces_the_plain_replay(eels_gait: GaitFile) -> None:
    robot = load_robot("eels")
    plain = replay_gait(eels_gait, robot, duration=SHORT)
    nominal = replay_gait(eels_gait, robot, duration=SHORT, variant=ModelVariant("nominal"))
    np.testing.assert_array_equal(nominal.chassis_origin, plain.chassis_origin)
    np.testing.assert_array_equal(nominal.position, plain.position)
    (result,) = replay_variants(eels_gait, robot, [STANDARD_VARIANTS[0]], duration=SHORT)
    along, across = line_coordinates(plain.chassis_origin)
    assert result.distance == along[-1] == plain.metrics().distance
    assert result.lateral_max == plain.metrics().lateral_divergence
    assert result.lateral_final == across[-1]
    assert result.completed and result.guard_clamps == 0


def test_a_result_can_be_measured_over_the_first_seconds_only(eels_gait: GaitFile) -> None:
    robot = load_robot("eels")
    plain = replay_gait(eels_gait, robot, duration=SHORT)
    until = 2.5
    result = replay_variant(eels_gait, robot, STANDARD_VARIANTS[0], SHORT, until=until)
    within = plain.time <= until + 1e-9
    along, across = line_coordinates(plain.chassis_origin[within])
    assert result.duration == plain.time[within][-1] <= until < plain.time[-1]
    assert result.distance == along[-1] and result.lateral_final == across[-1]
    assert result.lateral_max == np.abs(across).max()
    with pytest.raises(ValueError, match="until"):
        replay_variant(eels_gait, robot, STANDARD_VARIANTS[0], SHORT, until=0.0)


def test_variants_change_the_compiled_model() -> None:
    robot = load_robot("eels")
    nominal = SnakePhysics(robot).model
    links = [k + 1 for k in range(robot.links.count)]  # body 0 is the world

    slippery = SnakePhysics(robot, variant=ModelVariant("µ", friction=0.8)).model
    np.testing.assert_array_equal(slippery.geom_friction[:, 0], 0.8)
    np.testing.assert_array_equal(slippery.geom_friction[:, 1:], nominal.geom_friction[:, 1:])

    heavy = SnakePhysics(robot, variant=ModelVariant("m", mass_scale=1.1)).model
    np.testing.assert_allclose(heavy.body_mass[links], 11.0)
    np.testing.assert_allclose(heavy.body_inertia[links], 1.1 * nominal.body_inertia[links])
    assert heavy.body_subtreemass[1] == pytest.approx(1.1 * nominal.body_subtreemass[1])

    stiff = SnakePhysics(robot, variant=ModelVariant("pd", kp_scale=1.1, kd_scale=0.9)).model
    kp, kd = servo_gains(robot)  # the gains the command frame carries, then scaled
    np.testing.assert_allclose(stiff.actuator_gainprm[:, 0], 1.1 * kp)
    np.testing.assert_allclose(stiff.actuator_biasprm[:, 1], -1.1 * kp)
    np.testing.assert_allclose(stiff.actuator_biasprm[:, 2], -0.9 * kd)
    np.testing.assert_array_equal(stiff.body_mass, nominal.body_mass)


def test_link_capsules_touch_only_at_the_joints() -> None:
    robot = load_robot("seels")
    length, radius = robot.links.length, robot.links.radius
    cases: tuple[tuple[CapsuleKind, float], ...] = (("overlap", 2 * radius), ("link", 0.0))
    for capsules, overlap in cases:
        physics = SnakePhysics(robot, variant=ModelVariant("c", capsules=capsules))
        m, d = physics.model, physics.data
        geoms = _link_geoms(physics)
        half = m.geom_size[geoms, 1]
        if capsules == "link":
            np.testing.assert_allclose(half + radius, length / 2)
        np.testing.assert_allclose(m.geom_pos[geoms], [[length / 2, 0, 0]] * len(geoms))
        np.testing.assert_allclose(m.geom_size[geoms, 0], radius)
        # Straight at rest: the head cap of one capsule against the tail cap of the next.
        axis = physics.link_axes()  # towards the next link
        tips = d.geom_xpos[geoms] + (half + radius)[:, None] * axis
        tails = d.geom_xpos[geoms] - (half + radius)[:, None] * axis
        np.testing.assert_allclose(
            np.sum((tips[:-1] - tails[1:]) * axis[:-1], axis=1), overlap, atol=1e-12
        )
        np.testing.assert_allclose(physics.link_positions()[:, 2], radius)  # still on the ground
        np.testing.assert_allclose(m.body_mass[1:], robot.links.mass)


def test_variants_change_the_replay_and_stay_in_bounds(eels_gait: GaitFile) -> None:
    results = replay_variants(eels_gait, load_robot("eels"), STANDARD_VARIANTS, duration=SHORT)
    assert [r.variant for r in results] == [v.name for v in STANDARD_VARIANTS]
    nominal, *others = results
    for result in others:
        assert result.distance != nominal.distance, result.variant
    for result in results:
        assert result.completed, result.variant
        assert result.distance > 0.5
        assert 0.0 <= result.rolling_share <= 1.0
        assert -math.pi < result.heading_change <= math.pi
        assert result.lateral_max >= abs(result.lateral_final)
    table = format_results(results)
    assert all(v.name in table for v in STANDARD_VARIANTS)


def test_variants_are_validated() -> None:
    with pytest.raises(ValueError, match="capsules"):
        ModelVariant("bad", capsules="sphere")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mass_scale"):
        ModelVariant("bad", mass_scale=0.0)
    with pytest.raises(ValueError, match="friction"):
        ModelVariant("bad", friction=-1.0)
    with pytest.raises(ValueError, match="µ once"):
        SnakePhysics(load_robot("eels"), friction=0.5, variant=ModelVariant("µ", friction=0.8))


def test_rolling_share_of_known_velocities() -> None:
    r, w = 0.08, 2.0
    axes = np.array([[1.0, 0.0, 0.0]])
    spin = np.array([[w, 0.0, 0.0]])
    rolling = np.array([[0.0, -r * w, 0.0]])  # a capsule along x rolling: v = r ω (a × ẑ)
    assert rolling_share(axes, spin, rolling, r) == pytest.approx(1.0)
    assert rolling_share(axes, spin, 2 * rolling, r) == pytest.approx(0.5)  # half slips
    assert rolling_share(axes, spin, -rolling, r) == 0.0  # spinning against the motion
    assert rolling_share(axes, spin, 0.5 * rolling, r) == pytest.approx(1.0)  # clipped
    assert rolling_share(axes, 0 * spin, rolling, r) == 0.0  # sliding without spin
    assert rolling_share(axes, spin, 0 * rolling, r) == 0.0  # nothing moved
    # Yawing about z and moving along the axis are no rolling; vertical speed is no motion.
    assert rolling_share(axes, np.array([[0.0, 0.0, w]]), np.array([[1.0, 0.0, 5.0]]), r) == 0.0
    with pytest.raises(ValueError, match="shape"):
        rolling_share(axes, spin[:, :2], rolling, r)


def test_a_straight_chain_rolling_on_the_ground_rolls() -> None:
    robot = load_robot("eels")
    physics = SnakePhysics(robot)
    r, w = robot.links.radius, 3.0
    samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def sample() -> None:
        angular, linear = physics.link_velocities()
        samples.append((physics.link_axes(), angular, linear))

    # The head's free joint: world linear velocity, then angular velocity in its own frame.
    physics.data.qvel[:6] = [0.0, -r * w, 0.0, w, 0.0, 0.0]
    mujoco.mj_forward(physics.model, physics.data)
    sample()
    np.testing.assert_allclose(samples[0][1], [[w, 0.0, 0.0]] * robot.links.count, atol=1e-12)
    np.testing.assert_allclose(samples[0][2], [[0.0, -r * w, 0.0]] * robot.links.count, atol=1e-12)
    for _ in range(20):  # 0.2 s of free rolling, the joints held straight
        physics.command(np.zeros(robot.n_joints))
        sample()
    axes, angular, linear = (np.array(s) for s in zip(*samples, strict=True))
    assert np.abs(linear[-1, :, 1]).min() > 0.5 * r * w  # still going
    assert rolling_share(axes, angular, linear, r) > 0.97
    # The same speed without the spin, at the first instant: all sliding.
    physics.reset()
    physics.data.qvel[:6] = [0.0, -r * w, 0.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(physics.model, physics.data)
    angular, linear = physics.link_velocities()
    assert rolling_share(physics.link_axes(), angular, linear, r) == 0.0


def test_heading_change_wraps() -> None:
    def chain(yaw: float) -> np.ndarray:
        # Tail at the origin, head (module 0) ahead along ``yaw``: five modules.
        steps = np.arange(5)[::-1, None] * 0.4
        return steps * np.array([math.cos(yaw), math.sin(yaw), 0.0])

    assert body_heading(chain(0.3)) == pytest.approx(0.3)
    assert body_heading(chain(math.radians(170))) == pytest.approx(math.radians(170))
    turn = heading_change(chain(math.radians(170)), chain(math.radians(-170)))
    assert turn == pytest.approx(math.radians(20))  # not -340°
    turn = heading_change(chain(math.radians(-170)), chain(math.radians(170)))
    assert turn == pytest.approx(math.radians(-20))
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-4 * math.pi + 0.1) == pytest.approx(0.1)


def test_worst_case_picks_least_distance_and_most_lateral() -> None:
    base = VariantResult("a", 5.0, 1.0, 0.5, 0.0, 0.2, 10.0, 0, False, None)
    results = [
        base,
        replace(base, variant="short", distance=3.0),
        replace(base, variant="wide", lateral_max=2.0),
    ]
    worst = worst_case(results)
    assert worst.least_distance.variant == "short"
    assert worst.most_lateral.variant == "wide"
    with pytest.raises(ValueError, match="no results"):
        worst_case([])
    assert not replace(base, tracking_fault=True).completed
    assert not replace(base, diverged="boom").completed
