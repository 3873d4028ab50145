"""Property tests: whatever the gait, state and dt, the guards keep every command safe."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("hypothesis")
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from onboard.guards import Envelope, rate_limit_ramp, setpoint_guards
from shared.gaiteval import GaitCoefficients, positions
from shared.robot import load_robot

ROBOT = load_robot("eels")
ENVELOPE = Envelope.for_robot(ROBOT)
RATES = ROBOT.velocity_limits()
J = ROBOT.n_joints
TWIST = np.array([j.kind == "twist" for j in ROBOT.joints])
TWIST_LIMIT = 2 * math.pi - ROBOT.safety.twist_margin


@st.composite
def wild_gaits(draw: st.DrawFn) -> GaitCoefficients:
    k = draw(st.integers(1, 4))
    return GaitCoefficients(
        offset=draw(arrays(np.float64, (J,), elements=st.floats(-10, 10))),
        amplitude=draw(arrays(np.float64, (J, k), elements=st.floats(0, 10))),
        frequency_hz=draw(arrays(np.float64, (J, k), elements=st.floats(0, 20))),
        phase=draw(arrays(np.float64, (J, k), elements=st.floats(-4, 4))),
    )


@settings(max_examples=150, deadline=None)
@given(
    wild_gaits(),
    st.floats(0.001, 0.05),
    arrays(np.float64, (J,), elements=st.floats(-1, 1)),
)
def test_any_gait_through_the_guards_stays_in_envelope_and_rate(
    gait: GaitCoefficients, dt: float, start_fraction: np.ndarray
) -> None:
    state = ENVELOPE.lower + (start_fraction + 1) / 2 * (ENVELOPE.upper - ENVELOPE.lower)
    for t in np.arange(50) * dt:
        command, _, _ = setpoint_guards(state, positions(gait, t), ENVELOPE, RATES, dt)
        assert np.all(command >= ENVELOPE.lower)
        assert np.all(command <= ENVELOPE.upper)
        assert np.all(np.abs(command - state) <= RATES * dt * (1 + 1e-12))
        assert np.all(np.abs(command[TWIST]) <= TWIST_LIMIT)  # windup never passes the margin
        state = command


@settings(max_examples=150, deadline=None)
@given(
    arrays(np.float64, (J,), elements=st.floats(-6, 6)),
    arrays(np.float64, (J,), elements=st.floats(-1e6, 1e6)),
    st.floats(0.0005, 0.1),
    st.integers(1, 20),
)
def test_ramp_never_exceeds_the_rate(
    previous: np.ndarray, desired: np.ndarray, dt: float, cycles: int
) -> None:
    ramp, _ = rate_limit_ramp(previous, desired, RATES, dt, cycles)
    steps = np.diff(np.vstack([previous, ramp]), axis=0)
    assert np.all(np.abs(steps) <= RATES * dt * (1 + 1e-9))
