"""The proved bounds at their edges: coarse sampling, exact periods, the analytic fallback.

Written to kill mutmut survivors of ``shared/gaiteval.py`` (``benchmarks/mutation.py``): each test
pins a property of :func:`shared.gaiteval.gait_bounds` or :func:`common_period` that a plausible
slip in their arithmetic would break.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.gaiteval import (
    MAX_PERIOD_SAMPLES,
    MAX_SAMPLE_WORK,
    MAX_SAMPLED_PERIOD,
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
from shared.gaitfile import FourierComponent, FourierForm, FourierJoint


def _gait(offset: float, rows: list[tuple[float, float, float]]) -> GaitCoefficients:
    """One joint: (amplitude, frequency Hz, phase) per sine."""
    a, f, p = (np.array([[r[i] for r in rows]]) for i in range(3))
    return GaitCoefficients(np.array([offset]), a, f, p)


def _dense_extrema(c: GaitCoefficients, period: float) -> tuple[float, float, float, float]:
    t = np.linspace(0.0, period, 400_001)
    phi, phi_dot = evaluate(c, t)
    return (
        float(phi.min()),
        float(phi.max()),
        float(np.abs(phi_dot).max()),
        float(np.abs(accelerations(c, t)).max()),
    )


@pytest.mark.parametrize("phase", [0.0, 0.3, 1.1, math.pi / 16, 2.9])
def test_coarse_sampling_stays_a_bound(phase: float) -> None:
    """With only 16 samples a period (step far coarser than the gait) the peaks fall between
    samples: only the h/2 margins keep the bounds true."""
    c = _gait(0.2, [(1.0, 0.5, phase), (0.4, 1.5, 2 * phase + 0.7), (0.1, 2.5, 0.0)])
    bounds = gait_bounds(c, step=10.0)  # → the minimum of 16 samples over the 2 s period
    low, high, speed, accel = _dense_extrema(c, 2.0)
    assert bounds.period == 2.0
    assert bounds.lowest[0] <= low and high <= bounds.highest[0]
    assert speed <= bounds.max_abs_velocity[0]
    assert accel <= bounds.max_abs_acceleration[0]
    assert bounds.max_abs_position[0] == max(abs(bounds.lowest[0]), abs(bounds.highest[0]))


def test_fine_sampling_is_tight_on_every_derivative() -> None:
    c = _gait(-0.3, [(1.0, 0.5, 0.0), (0.5, 1.5, 2.0), (0.2, 2.0, 1.0)])
    bounds, analytic = gait_bounds(c), analytic_bounds(c)
    low, high, speed, accel = _dense_extrema(c, 2.0)
    assert bounds.lowest[0] == pytest.approx(low, abs=5e-3)
    assert bounds.highest[0] == pytest.approx(high, abs=5e-3)
    assert bounds.max_abs_velocity[0] == pytest.approx(speed, rel=1e-2)
    assert bounds.max_abs_acceleration[0] == pytest.approx(accel, rel=2e-2)
    # ... where the triangle inequality overstates each of them.
    assert analytic.max_abs_velocity[0] > 1.05 * speed
    assert analytic.max_abs_acceleration[0] > 1.05 * accel
    assert analytic.highest[0] > high + 0.05 and analytic.lowest[0] < low - 0.05


def test_without_a_period_the_analytic_bounds_are_returned() -> None:
    c = _gait(0.1, [(1.0, 0.5, 0.0), (0.5, math.sqrt(2.0), 0.0)])
    assert common_period(c) is None
    bounds, analytic = gait_bounds(c), analytic_bounds(c)
    assert bounds.period is None
    for name in ("lowest", "highest", "max_abs_position", "max_abs_velocity"):
        np.testing.assert_array_equal(getattr(bounds, name), getattr(analytic, name))
    np.testing.assert_array_equal(bounds.max_abs_acceleration, analytic.max_abs_acceleration)


def test_analytic_bounds_are_the_sums() -> None:
    c = _gait(-0.25, [(0.5, 1.0, 0.3), (0.25, 2.0, 1.0)])
    b = analytic_bounds(c)
    w1, w2 = 2 * math.pi, 4 * math.pi
    assert b.lowest[0] == -0.25 - 0.75 and b.highest[0] == -0.25 + 0.75
    assert b.max_abs_position[0] == 0.25 + 0.75
    assert b.max_abs_velocity[0] == pytest.approx(0.5 * w1 + 0.25 * w2)
    assert b.max_abs_acceleration[0] == pytest.approx(0.5 * w1**2 + 0.25 * w2**2)
    assert b.period is None


def test_common_period_edges() -> None:
    # The limit itself is allowed; a period just past it is not.
    at_limit = _gait(0.0, [(0.1, 2.0**-6, 0.0), (0.1, 3 * 2.0**-6, 0.0)])
    assert common_period(at_limit) == 64.0  # within MAX_SAMPLED_PERIOD
    assert common_period(at_limit, max_period=MAX_SAMPLED_PERIOD / 4) is None
    assert common_period(at_limit, max_period=64.0) == 64.0
    assert common_period(at_limit, max_period=63.999) is None
    # A still component (f = 0, a constant) and a zero-amplitude one do not count; the sign of
    # a frequency does not matter.
    mixed = _gait(0.0, [(0.3, 0.0, 1.0), (0.0, 0.3, 0.0), (0.2, -0.5, 0.0), (0.1, 1.5, 0.0)])
    assert common_period(mixed) == 2.0
    assert common_period(_gait(0.0, [(0.3, 0.0, 1.0)])) is None


def test_bounds_of_many_joints_are_per_joint() -> None:
    c = GaitCoefficients(
        np.array([0.0, 1.0]),
        np.array([[1.0, 0.0], [0.5, 0.5]]),
        np.array([[0.5, 1.0], [0.5, 1.0]]),
        np.array([[0.0, 0.0], [0.0, math.pi / 2]]),
    )
    b = gait_bounds(c)
    assert b.period == 2.0
    assert b.max_abs_velocity[0] == pytest.approx(math.pi, rel=1e-3)  # one sine: exact
    assert b.highest[0] == pytest.approx(1.0, abs=1e-5) and b.lowest[0] == pytest.approx(
        -1.0, abs=1e-5
    )
    low, high, speed, _ = _dense_extrema(
        GaitCoefficients(c.offset[1:], c.amplitude[1:], c.frequency_hz[1:], c.phase[1:]), 2.0
    )
    assert b.highest[1] >= high and b.lowest[1] <= low and b.max_abs_velocity[1] >= speed
    assert b.highest[1] == pytest.approx(high, abs=5e-3)


@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan, math.inf])
def test_a_bad_step_is_refused(step: float) -> None:
    with pytest.raises(ValueError, match=r"^step must be a positive number of seconds"):
        gait_bounds(_gait(0.0, [(0.1, 0.5, 0.0)]), step=step)


def _peak_at_zero(c: GaitCoefficients) -> GaitCoefficients:
    """``c`` shifted in time so that its largest |φ̇| falls exactly on t = 0 (a sample)."""
    t = np.linspace(0.0, 2.0, 2_000_001)
    peak = float(t[int(np.argmax(np.abs(evaluate(c, t)[1][:, 0])))])
    phase = np.mod(c.phase + 2 * math.pi * c.frequency_hz * peak, 2 * math.pi)
    return GaitCoefficients(c.offset, c.amplitude, c.frequency_hz, phase)


def test_the_velocity_bound_is_the_sampled_peak_plus_the_documented_margin() -> None:
    """With the true peak on a sample, the bound is that peak + (acceleration bound) × h/2 +
    the rounding allowance 1e-9 × (analytic bound + 1): nothing more, nothing less."""
    c = _peak_at_zero(_gait(0.0, [(1.0, 0.5, 0.0), (0.5, 1.5, 2.0), (0.2, 2.0, 1.0)]))
    step = 2.0 / 64  # 64 samples a period
    b, analytic = gait_bounds(c, step=step), analytic_bounds(c)
    peak = abs(float(evaluate(c, 0.0)[1][0]))
    half = 0.5 * step * (1.0 + 1e-9)
    expected = peak + b.max_abs_acceleration[0] * half + 1e-9 * (analytic.max_abs_velocity[0] + 1)
    assert b.max_abs_velocity[0] < analytic.max_abs_velocity[0]  # the tight one was taken
    assert b.max_abs_velocity[0] == pytest.approx(expected, rel=0, abs=1e-10)


def test_the_acceleration_margin_uses_the_jerk_bound() -> None:
    c = _gait(0.0, [(1.0, 0.5, 0.0), (0.5, 1.5, 2.0)])
    step = 2.0 / 2000
    b, analytic = gait_bounds(c, step=step), analytic_bounds(c)
    t = np.arange(2000) * (2.0 / 2000)
    sampled = float(np.abs(accelerations(c, t)).max())
    jerk = float((c.amplitude * (2 * math.pi * c.frequency_hz) ** 3).sum())
    expected = (
        sampled + jerk * 0.5 * step * (1 + 1e-9) + 1e-9 * (analytic.max_abs_acceleration[0] + 1)
    )
    assert b.max_abs_acceleration[0] == pytest.approx(
        min(expected, analytic.max_abs_acceleration[0]), rel=0, abs=1e-12
    )
    assert expected < analytic.max_abs_acceleration[0]  # the sampled one was taken


def test_a_coarse_step_still_takes_sixteen_samples() -> None:
    c = _gait(0.0, [(1.0, 0.5, 0.3), (0.5, 1.5, 2.0)])
    assert gait_bounds(c, step=100.0).samples == 16
    assert gait_bounds(c, step=2.0 / 40).samples == 40
    assert gait_bounds(c, step=2.0 / 40 * 0.999).samples == 41
    assert gait_bounds(c).samples == 2000  # the default step, 1 ms
    unrelated = _gait(0.0, [(1.0, 0.5, 0.0), (0.5, math.sqrt(2.0), 0.0)])
    assert gait_bounds(unrelated).samples is None


def test_every_sample_of_the_period_counts_the_first_included() -> None:
    """φ's largest value sits on t = 0: the sampled range must include it exactly."""
    c = _gait(0.0, [(1.0, 0.5, math.pi / 2), (0.3, 1.0, math.pi / 2)])  # both peak at t = 0
    b = gait_bounds(c, step=2.0 / 16)
    v_bound = b.max_abs_velocity[0]
    # highest = max over samples (= φ(0) = 1.3) + v·h/2 + slack, and never above analytic 1.3.
    assert b.highest[0] == pytest.approx(1.3, abs=1e-12)
    assert b.lowest[0] >= -1.3 and v_bound > 0


def test_each_joint_gets_its_own_tight_bounds() -> None:
    """A slow joint beside a fast one: each bound is that joint's, not the largest of all."""
    # Phases where the triangle inequality overstates the acceleration by 11 %.
    small = [(0.1, 0.5, 0.0), (0.05, 1.5, 1.0), (0.02, 2.0, 1.0)]
    big = [(1.0, 0.5, 0.0), (0.5, 1.5, 1.0), (0.2, 2.0, 1.0)]
    rows = [small, big]
    c = GaitCoefficients(
        np.array([0.5, -0.2]),
        np.array([[a for a, _, _ in r] for r in rows]),
        np.array([[f for _, f, _ in r] for r in rows]),
        np.array([[p for _, _, p in r] for r in rows]),
    )
    b = gait_bounds(c)
    t = np.linspace(0.0, 2.0, 200_001)
    phi, phi_dot = evaluate(c, t)
    acc = np.abs(accelerations(c, t)).max(axis=0)
    np.testing.assert_allclose(b.max_abs_velocity, np.abs(phi_dot).max(axis=0), rtol=1e-2)
    np.testing.assert_allclose(b.max_abs_acceleration, acc, rtol=2e-2)
    np.testing.assert_allclose(b.highest, phi.max(axis=0), atol=1e-2)
    np.testing.assert_allclose(b.lowest, phi.min(axis=0), atol=1e-2)


def test_float32_times_are_evaluated_in_float64() -> None:
    c = _gait(0.1, [(1.0, 0.5, 0.3), (0.5, 37.0, 2.0)])
    t32 = np.linspace(0.0, 1000.0, 101, dtype=np.float32)
    for a, b in zip(evaluate(c, t32), evaluate(c, t32.astype(np.float64)), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(accelerations(c, t32), accelerations(c, t32.astype(np.float64)))


def test_a_zero_dimensional_time_gives_one_row() -> None:
    c = GaitCoefficients(
        np.array([0.1, -0.2]),
        np.array([[0.5], [0.3]]),
        np.array([[0.5], [1.0]]),
        np.array([[0.0], [1.0]]),
    )
    for t in (np.array(0.7), 0.7):
        position, velocity = evaluate(c, t)
        assert position.shape == velocity.shape == (2,)
        np.testing.assert_allclose(position, positions(c, np.array([0.7]))[0])
        np.testing.assert_allclose(velocity, velocities(c, np.array([0.7]))[0])
        acceleration = accelerations(c, t)
        assert acceleration.shape == (2,)
        np.testing.assert_allclose(acceleration, accelerations(c, np.array([0.7]))[0])


def test_bad_coefficients_and_times_say_what_is_wrong() -> None:
    one = np.ones((1, 1))
    with pytest.raises(ValueError, match=r"^offset must be \(joint,\), got shape \(1, 1\)$"):
        GaitCoefficients(one, one, one, one)
    with pytest.raises(ValueError, match=r"^phase shape \(1, 2\) != amplitude \(1, 1\)$"):
        GaitCoefficients(np.ones(1), one, one, np.ones((1, 2)))
    with pytest.raises(ValueError, match=r"^offset holds NaN or inf$"):
        GaitCoefficients(np.array([math.nan]), one, one, one)
    c = GaitCoefficients(np.ones(1), one, one, one)
    for call in (lambda: evaluate(c, math.inf), lambda: evaluate(c, np.array([0.0, math.nan]))):
        with pytest.raises(ValueError, match=r"^t holds NaN or inf$"):
            call()
    with pytest.raises(ValueError, match=r"^t holds NaN or inf$"):
        GaitClock(c, 0.01)(math.nan)


def test_gait_clock_resyncs_every_resync_every_steps() -> None:
    c = _gait(0.0, [(0.5, 0.5, 0.0)])
    clock = GaitClock(c, 0.01)
    for k in range(2003):
        clock(k * 0.01)
    assert clock.resyncs == 3  # the first call, then after each 1000 turns (the default)
    every = GaitClock(c, 0.01, resync_every=1)  # the smallest allowed: exact every other call
    for k in range(10):
        every(k * 0.01)
    assert every.resyncs == 5
    with pytest.raises(ValueError, match="resync_every"):
        GaitClock(c, 0.01, resync_every=0)


def test_gait_clock_schedule_tolerance_is_sixteen_ulps() -> None:
    c = _gait(0.0, [(0.5, 0.5, 0.0)])
    clock = GaitClock(c, 0.25)
    clock(1.0)
    expected = 1.25
    clock(expected + 16 * math.ulp(expected))  # on schedule: a turn, no resync
    assert clock.resyncs == 1
    clock(clock._t + 0.25 + 17 * math.ulp(clock._t + 0.25))  # off schedule: exact again
    assert clock.resyncs == 2


def test_coefficients_of_a_form_and_of_a_one_sine_gait() -> None:
    form = FourierForm(
        kind="fourier",
        joints=(
            FourierJoint(
                joint="j0",
                offset=1,
                components=(FourierComponent(amplitude=0.5, frequency_hz=0.5, phase=0.0),),
            ),
        ),
    )
    c = coefficients(form)
    assert c.amplitude.shape == (1, 1)  # K = 1: no padded column
    assert c.offset.dtype == np.float64 and c.offset[0] == 1.0


def test_the_position_range_is_the_sampled_extreme_plus_the_documented_margin() -> None:
    """Two joints of different size, each with its top and bottom on samples: the range is
    the sampled extreme ± (velocity bound × h/2 + 1e-9 × (|β| + Σ|A| + 1)), per joint."""
    step = 2.0 / 64
    t = np.arange(64) * step
    rows = [[(1.0, 0.5, 0.0), (0.5, 1.0, 0.4)], [(0.2, 0.5, 0.0), (0.1, 1.0, 0.4)]]
    c = GaitCoefficients(
        np.array([0.3, -0.1]),
        np.array([[a for a, _, _ in r] for r in rows]),
        np.array([[f for _, f, _ in r] for r in rows]),
        np.array([[p for _, _, p in r] for r in rows]),
    )
    b = gait_bounds(c, step=step)
    phi = evaluate(c, t)[0]
    half = 0.5 * step * (1 + 1e-9)
    slack = 1e-9 * (np.abs(c.offset) + c.amplitude.sum(axis=1) + 1.0)
    high = phi.max(axis=0) + b.max_abs_velocity * half + slack
    low = phi.min(axis=0) - b.max_abs_velocity * half - slack
    analytic = analytic_bounds(c)
    np.testing.assert_allclose(b.highest, np.minimum(analytic.highest, high), rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.lowest, np.maximum(analytic.lowest, low), rtol=0, atol=1e-12)
    assert np.all(high < analytic.highest) and np.all(low > analytic.lowest)


def test_the_sampling_work_is_bounded() -> None:
    """A long period with many sines takes fewer samples, never more than MAX_SAMPLE_WORK sines
    in all, and falls back to the analytic bounds when fewer than 16 are affordable."""
    f0 = 2.0**-6  # a 64 s period
    k = 256
    c = GaitCoefficients(
        np.zeros(20),
        np.full((20, k), 1e-3),
        np.tile(f0 * np.arange(1, k + 1, dtype=np.float64), (20, 1)),
        np.zeros((20, k)),
    )
    b = gait_bounds(c)
    assert b.samples is not None and b.samples * c.amplitude.size <= MAX_SAMPLE_WORK
    assert b.samples == MAX_SAMPLE_WORK // c.amplitude.size
    huge = GaitCoefficients(
        np.zeros(2000),
        np.full((2000, k), 1e-3),
        np.tile(f0 * np.arange(1, k + 1, dtype=np.float64), (2000, 1)),
        np.zeros((2000, k)),
    )
    assert MAX_SAMPLE_WORK // huge.amplitude.size < 16
    assert gait_bounds(huge).samples is None  # the analytic bounds
    one = _gait(0.0, [(0.5, f0, 0.0)])  # 64 s at 0.1 ms would be 640,000 samples
    assert gait_bounds(one, step=1e-4).samples == MAX_PERIOD_SAMPLES
