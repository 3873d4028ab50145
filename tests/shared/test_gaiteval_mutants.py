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
    MAX_SAMPLED_PERIOD,
    GaitCoefficients,
    accelerations,
    analytic_bounds,
    common_period,
    evaluate,
    gait_bounds,
)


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
