"""Property tests: the analytic and the tightened bounds hold at every sampled instant."""

from __future__ import annotations

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from shared.gaiteval import (  # noqa: E402
    GaitCoefficients,
    accelerations,
    analytic_bounds,
    common_period,
    evaluate,
    gait_bounds,
)

finite = st.floats(-3.0, 3.0, allow_nan=False)


@st.composite
def gait_coefficients(draw: st.DrawFn) -> GaitCoefficients:
    joints = draw(st.integers(1, 6))
    k = draw(st.integers(1, 5))
    shape = (joints, k)
    return GaitCoefficients(
        offset=draw(arrays(np.float64, (joints,), elements=finite)),
        amplitude=draw(arrays(np.float64, shape, elements=st.floats(0.0, 2.0))),
        frequency_hz=draw(arrays(np.float64, shape, elements=st.floats(0.0, 5.0))),
        phase=draw(arrays(np.float64, shape, elements=finite)),
    )


@settings(max_examples=200, deadline=None)
@given(gait_coefficients(), arrays(np.float64, (64,), elements=st.floats(0.0, 1e4)))
def test_bounds_hold_everywhere(c: GaitCoefficients, t: np.ndarray) -> None:
    bounds = analytic_bounds(c)
    phi, phi_dot = evaluate(c, t)
    tolerance = 1e-9
    assert np.all(np.abs(phi) <= bounds.max_abs_position + tolerance)
    assert np.all(np.abs(phi_dot) <= bounds.max_abs_velocity + tolerance)
    assert np.all(np.abs(accelerations(c, t)) <= bounds.max_abs_acceleration + tolerance * 100)


@st.composite
def periodic_gaits(draw: st.DrawFn) -> GaitCoefficients:
    """Harmonics n·f0 of a fundamental on the 2⁻²⁴ Hz grid the studio's fits use."""
    joints = draw(st.integers(1, 5))
    k = draw(st.integers(1, 6))
    shape = (joints, k)
    f0 = draw(st.integers(1, 2**24)) * 2.0**-24  # up to 1 Hz
    orders = draw(arrays(np.int64, shape, elements=st.integers(1, 12)))
    return GaitCoefficients(
        offset=draw(arrays(np.float64, (joints,), elements=finite)),
        amplitude=draw(arrays(np.float64, shape, elements=st.floats(0.0, 1.0))),
        frequency_hz=f0 * orders.astype(np.float64),
        phase=draw(arrays(np.float64, shape, elements=finite)),
    )


@settings(max_examples=60, deadline=None)
@given(periodic_gaits(), st.integers(0, 2**31))
def test_tight_bounds_hold_between_dense_samples_and_analytic(
    c: GaitCoefficients, seed: int
) -> None:
    """Never below the true maximum (dense samples over several periods at random offsets),
    never above the analytic bound."""
    tight, analytic = gait_bounds(c), analytic_bounds(c)
    period = common_period(c)
    moving = bool(np.any((c.amplitude > 0) & (c.frequency_hz > 0)))
    assert (period is not None) == moving or period is None
    start = np.random.default_rng(seed).uniform(0.0, 1e3)
    span = 3.0 * (period if period is not None else 1.0)
    t = start + np.linspace(0.0, span, 40_001)
    phi, phi_dot = evaluate(c, t)
    tolerance = 1e-9
    assert np.all(phi.max(axis=0) <= tight.highest + tolerance)
    assert np.all(phi.min(axis=0) >= tight.lowest - tolerance)
    assert np.all(np.abs(phi_dot).max(axis=0) <= tight.max_abs_velocity + tolerance)
    assert np.all(np.abs(accelerations(c, t)).max(axis=0) <= tight.max_abs_acceleration + 1e-7)
    assert np.all(tight.max_abs_velocity <= analytic.max_abs_velocity)
    assert np.all(tight.max_abs_acceleration <= analytic.max_abs_acceleration)
    assert np.all(tight.highest <= analytic.highest) and np.all(tight.lowest >= analytic.lowest)
    assert np.all(tight.max_abs_position <= analytic.max_abs_position)


@settings(max_examples=100, deadline=None)
@given(gait_coefficients(), arrays(np.float64, (64,), elements=st.floats(0.0, 1e4)))
def test_gait_bounds_hold_for_any_coefficients(c: GaitCoefficients, t: np.ndarray) -> None:
    bounds = gait_bounds(c)
    phi, phi_dot = evaluate(c, t)
    assert np.all(phi <= bounds.highest + 1e-9) and np.all(phi >= bounds.lowest - 1e-9)
    assert np.all(np.abs(phi_dot) <= bounds.max_abs_velocity + 1e-9)
