"""Property tests: the analytic bounds hold at every sampled instant, for any coefficients."""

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
    evaluate,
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
