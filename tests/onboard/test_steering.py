"""onboard.steering: the amplitude taper, the steered set-points, the heading controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from onboard.steering import (
    HeadingController,
    SteeringGains,
    amplitude_taper,
    steer_targets,
    wrap_angle,
)
from shared.robot import load_robot


def test_the_taper_runs_head_to_tail_on_the_bends_only() -> None:
    robot = load_robot("eels")
    taper = amplitude_taper([j.kind for j in robot.joints])
    bends = [j for j, joint in enumerate(robot.joints) if joint.kind == "bend"]
    twists = [j for j, joint in enumerate(robot.joints) if joint.kind == "twist"]
    assert taper[bends[0]] == -1.0 and taper[bends[-1]] == 1.0
    assert np.all(np.diff(taper[bends]) > 0)
    assert np.all(taper[twists] == 0.0)
    assert np.all(amplitude_taper(["bend"]) == 0.0)


def test_steered_targets_and_their_rate_agree() -> None:
    rng = np.random.default_rng(3)
    offset, amplitude = rng.normal(size=6), rng.uniform(0.1, 1.0, 6)
    taper = np.linspace(-1.0, 1.0, 6)

    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        phi = offset + amplitude * np.sin(2.0 * t)
        phi_dot = 2.0 * amplitude * np.cos(2.0 * t)
        u, u_dot = 0.1 * math.sin(t), 0.1 * math.cos(t)
        return steer_targets(phi, phi_dot, offset, taper, u, u_dot)

    h = 1e-6
    for t in (0.0, 0.7, 2.3):
        numeric = (at(t + h)[0] - at(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(at(t)[1], numeric, atol=1e-6)
    phi = offset + amplitude
    steered, _ = steer_targets(phi, np.zeros(6), offset, taper, 0.0)
    np.testing.assert_array_equal(steered, phi)  # u = 0: the gait as it is


def test_the_swing_is_scaled_within_one_plus_u_max() -> None:
    rng = np.random.default_rng(4)
    taper = np.linspace(-1.0, 1.0, 8)
    for _ in range(200):
        offset, swing = rng.normal(size=8), rng.normal(size=8)
        u = float(rng.uniform(-0.2, 0.2))
        steered, _ = steer_targets(offset + swing, np.zeros(8), offset, taper, u)
        assert np.all(np.abs(steered - offset) <= 1.2 * np.abs(swing) + 1e-12)


def _gains(**changes: float) -> SteeringGains:
    values = {"kp": 2.0, "ki": 0.5, "u_max": 0.2, "u_rate_max": 0.2, "period": 1.0}
    values.update(changes)
    return SteeringGains(**values)


def test_the_output_is_limited_in_value_and_rate() -> None:
    controller = HeadingController(_gains())
    dt = 0.01
    outputs = [controller.update(1.0, dt) for _ in range(300)]
    u = np.array([o[0] for o in outputs])
    assert np.all(np.abs(np.diff(u)) <= 0.2 * dt + 1e-12)
    assert u.max() == pytest.approx(0.2)
    assert all(abs(rate) <= 0.2 + 1e-9 for _, rate in outputs)


def test_no_windup_while_saturated() -> None:
    controller = HeadingController(_gains())
    for _ in range(2000):  # 20 s against the limit
        controller.update(1.0, 0.01)
    assert controller.integral < 1.0  # a free integral would hold ~20 rad·s
    for _ in range(300):  # the error reverses: u leaves the limit within the rate bound
        controller.update(-0.05, 0.01)
    assert controller.u < 0.2


def test_the_error_is_averaged_over_one_period() -> None:
    controller = HeadingController(_gains(ki=0.0, u_rate_max=100.0))
    dt = 0.01
    for k in range(500):  # a wobble of one period, zero mean
        u, _ = controller.update(0.3 * math.sin(2 * math.pi * k * dt / 1.0), dt)
    assert abs(u) < 0.01


def test_bad_gains_are_refused() -> None:
    with pytest.raises(ValueError, match="period"):
        _gains(period=0.0)
    with pytest.raises(ValueError, match="finite"):
        _gains(kp=float("nan"))


def test_wrap_angle() -> None:
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert -math.pi <= wrap_angle(math.pi) < math.pi
