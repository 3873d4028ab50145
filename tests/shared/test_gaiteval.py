from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from shared.gaiteval import (
    GaitClock,
    GaitCoefficients,
    accelerations,
    analytic_bounds,
    coefficients,
    common_period,
    evaluate,
    gait_bounds,
    positions,
    velocities,
)
from shared.gaitfile import parse_gait


def test_fourier_matches_the_formula_written_out(example_gait_dict: dict[str, Any]) -> None:
    gait = parse_gait(json.dumps(example_gait_dict))
    c = coefficients(gait)
    t = 1.234
    got = positions(c, t)
    for n, joint in enumerate(gait.form.joints):
        want = joint.offset + sum(
            k.amplitude * math.sin(2 * math.pi * k.frequency_hz * t + k.phase)
            for k in joint.components
        )
        assert got[n] == pytest.approx(want, abs=1e-12)


def test_serpentoid_is_eq9_with_joint_index(example_gait_dict: dict[str, Any]) -> None:
    names = [j["joint"] for j in example_gait_dict["form"]["joints"]]
    amplitudes = [0.1 + 0.02 * n for n in range(len(names))]
    data = dict(
        example_gait_dict,
        form={
            "kind": "serpentoid",
            "omega_t": 2.0,
            "omega_s": 0.6,
            "joints": [
                {"joint": name, "amplitude": a, "offset": -0.05, "phase": 0.3 * n}
                for n, (name, a) in enumerate(zip(names, amplitudes, strict=True))
            ],
        },
    )
    c = coefficients(parse_gait(json.dumps(data)))
    t = np.linspace(0.0, 5.0, 11)
    n = np.arange(len(names))
    want = np.array(amplitudes) * np.sin(0.6 * n + 2.0 * t[:, None] + 0.3 * n) - 0.05
    np.testing.assert_allclose(positions(c, t), want, atol=1e-12)


def test_shapes_time_by_joint(example_gait_dict: dict[str, Any]) -> None:
    c = coefficients(parse_gait(json.dumps(example_gait_dict)))
    assert positions(c, 0.5).shape == (20,)
    assert velocities(c, np.zeros(7)).shape == (7, 20)
    assert accelerations(c, np.arange(3.0)).shape == (3, 20)
    with pytest.raises(ValueError, match="scalar or"):
        positions(c, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="NaN"):
        positions(c, float("nan"))


def test_derivatives_agree_with_finite_differences(example_gait_dict: dict[str, Any]) -> None:
    c = coefficients(parse_gait(json.dumps(example_gait_dict)))
    t = np.linspace(0.0, 4.0, 401)
    h = 1e-5
    phi, phi_dot = evaluate(c, t)
    np.testing.assert_allclose(
        phi_dot, (positions(c, t + h) - positions(c, t - h)) / (2 * h), atol=1e-6
    )
    np.testing.assert_allclose(
        accelerations(c, t), (velocities(c, t + h) - velocities(c, t - h)) / (2 * h), atol=1e-5
    )
    np.testing.assert_array_equal(phi, positions(c, t))


def test_bounds_are_the_triangle_inequality_and_tight_for_one_sine() -> None:
    c = GaitCoefficients(
        offset=np.array([0.2, -0.1]),
        amplitude=np.array([[0.5, 0.0], [0.3, 0.2]]),
        frequency_hz=np.array([[1.0, 0.0], [0.5, 2.0]]),
        phase=np.zeros((2, 2)),
    )
    bounds = analytic_bounds(c)
    np.testing.assert_allclose(bounds.max_abs_position, [0.7, 0.6])
    np.testing.assert_allclose(
        bounds.max_abs_velocity, [0.5 * 2 * math.pi, 0.3 * math.pi + 0.2 * 4 * math.pi]
    )
    np.testing.assert_allclose(
        bounds.max_abs_acceleration,
        [0.5 * (2 * math.pi) ** 2, 0.3 * math.pi**2 + 0.2 * (4 * math.pi) ** 2],
    )
    # A single sine reaches its bound: the dense maximum equals it.
    t = np.linspace(0.0, 1.0, 100_001)
    assert np.max(np.abs(positions(c, t)[:, 0])) == pytest.approx(0.7, abs=1e-8)


def test_coefficients_refuse_bad_arrays() -> None:
    with pytest.raises(ValueError, match="amplitude must be"):
        GaitCoefficients(np.zeros(2), np.zeros((3, 1)), np.zeros((3, 1)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="NaN"):
        GaitCoefficients(np.zeros(1), np.full((1, 1), np.nan), np.zeros((1, 1)), np.zeros((1, 1)))


def test_one_instant_equals_the_time_axis_path(example_gait_dict: dict[str, Any]) -> None:
    # The robot evaluates one instant per cycle through a faster path: it must agree.
    c = coefficients(parse_gait(json.dumps(example_gait_dict)))
    for t in (0.0, 0.37, 12.5, 1e4):
        phi, phi_dot = evaluate(c, t)
        np.testing.assert_allclose(phi, positions(c, np.array([t]))[0], atol=1e-12)
        np.testing.assert_allclose(phi_dot, velocities(c, np.array([t]))[0], atol=1e-12)
    with pytest.raises(ValueError, match="NaN"):
        evaluate(c, float("inf"))


def _random_gait(seed: int, joints: int = 20, k: int = 75) -> GaitCoefficients:
    rng = np.random.default_rng(seed)
    return GaitCoefficients(
        rng.uniform(-0.5, 0.5, joints),
        rng.uniform(0.0, 0.05, (joints, k)),
        rng.uniform(0.0, 10.0, (joints, k)),
        rng.uniform(-math.pi, math.pi, (joints, k)),
    )


@pytest.mark.parametrize("start", [0.0, 1e5])
@pytest.mark.parametrize("dt", [0.01, 0.001, 1 / 300])
def test_gait_clock_on_schedule_matches_the_formula(dt: float, start: float) -> None:
    # Up to 28 h into a run: the turned phasors agree with sin/cos of the exact argument, between
    # resyncs (the worst case) and across them.  At t = 1e5 s the times themselves are only
    # known to 1.5e-11 s, which is ~1e-9 rad of argument: the bounds allow that, no more
    # (the MIT codec's resolutions are ~4e-4 rad and ~0.03 rad/s).
    c = _random_gait(1)
    clock = GaitClock(c, dt, resync_every=1000)
    position_error = velocity_error = 0.0
    for k in range(5000):
        t = start + k * dt
        phi, phi_dot = clock(t)
        want_phi, want_dot = evaluate(c, t)
        position_error = max(position_error, float(np.abs(phi - want_phi).max()))
        velocity_error = max(velocity_error, float(np.abs(phi_dot - want_dot).max()))
    assert position_error < 1e-8
    assert velocity_error < 1e-6
    assert clock.resyncs == 5  # the first call, then every 1000 steps: the fast path ran


def test_gait_clock_resyncs_exactly_off_schedule() -> None:
    c = _random_gait(2, joints=3, k=4)
    clock = GaitClock(c, 0.01)
    clock(0.0)
    clock(0.01)
    assert clock.resyncs == 1
    for t in (0.0213, 5.0, 4.99):  # a late cycle, a jump, time going back
        phi, phi_dot = clock(t)
        want_phi, want_dot = evaluate(c, t)
        np.testing.assert_allclose(phi, want_phi, atol=1e-13)
        np.testing.assert_allclose(phi_dot, want_dot, atol=1e-13)
    assert clock.resyncs == 4
    first, _ = clock(5.0)
    second, _ = clock(5.01)
    assert second is not first  # the caller owns what it is given


def test_gait_clock_refuses_bad_input() -> None:
    c = _random_gait(3, joints=2, k=1)
    with pytest.raises(ValueError, match="dt"):
        GaitClock(c, 0.0)
    with pytest.raises(ValueError, match="resync_every"):
        GaitClock(c, 0.01, resync_every=0)
    with pytest.raises(ValueError, match="NaN"):
        GaitClock(c, 0.01)(float("nan"))


def test_common_period_is_exact_or_none() -> None:
    f0 = 12345 * 2.0**-16
    harmonic = GaitCoefficients(
        np.zeros(2),
        np.array([[0.3, 0.1], [0.2, 0.0]]),
        np.array([[2 * f0, 4 * f0], [6 * f0, math.pi]]),  # a zero amplitude does not count
        np.zeros((2, 2)),
    )
    assert common_period(harmonic) == pytest.approx(1.0 / (2 * f0), rel=1e-15)
    unrelated = GaitCoefficients(
        np.zeros(1), np.array([[0.3, 0.1]]), np.array([[0.7, math.pi / 3]]), np.zeros((1, 2))
    )
    assert common_period(unrelated) is None  # no period up to MAX_SAMPLED_PERIOD
    still = GaitCoefficients(np.ones(1), np.zeros((1, 1)), np.ones((1, 1)), np.zeros((1, 1)))
    assert common_period(still) is None


def test_gait_bounds_tighten_a_sum_of_harmonics_and_equal_one_sine() -> None:
    f0 = 2.0**-1  # 0.5 Hz
    # Two harmonics whose velocity peaks never meet: the analytic sum overstates by ~1.5×.
    c = GaitCoefficients(
        np.array([0.1]),
        np.array([[1.0, 0.5]]),
        np.array([[f0, 3 * f0]]),
        np.array([[0.0, math.pi]]),
    )
    t = np.linspace(0.0, 2.0, 200_001)
    true_speed = float(np.abs(velocities(c, t)).max())
    tight, analytic = gait_bounds(c), analytic_bounds(c)
    assert tight.period == 2.0
    assert true_speed <= tight.max_abs_velocity[0] <= 1.01 * true_speed
    assert analytic.max_abs_velocity[0] > 1.2 * true_speed
    one = GaitCoefficients(np.zeros(1), np.array([[0.7]]), np.array([[f0]]), np.zeros((1, 1)))
    np.testing.assert_allclose(gait_bounds(one).max_abs_velocity, 0.7 * 2 * math.pi * f0)
    with pytest.raises(ValueError, match="step"):
        gait_bounds(c, step=0.0)
