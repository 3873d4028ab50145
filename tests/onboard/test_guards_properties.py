"""Property tests: whatever the gait, state and dt, the guards keep every command safe."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("hypothesis")
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from onboard.guards import (
    Envelope,
    rate_limit_ramp,
    setpoint_guards,
    setpoint_guards_track,
    tracking_error,
    tracking_error_run,
)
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


@settings(max_examples=150, deadline=None)
@given(
    arrays(np.float64, (J,), elements=st.floats(-1, 1)),
    st.integers(1, 12).flatmap(lambda n: arrays(np.float64, (n, J), elements=st.floats(-20, 20))),
    st.floats(0.0005, 0.1),
)
def test_guards_over_a_track_equal_the_guards_cycle_by_cycle(
    start_fraction: np.ndarray, targets: np.ndarray, dt: float
) -> None:
    state = ENVELOPE.lower + (start_fraction + 1) / 2 * (ENVELOPE.upper - ENVELOPE.lower)
    commands, enveloped, limited = setpoint_guards_track(state, targets, ENVELOPE, RATES, dt)
    want_enveloped = want_limited = 0
    for target, command in zip(targets, commands, strict=True):
        state, inside, rate = setpoint_guards(state, target, ENVELOPE, RATES, dt)
        np.testing.assert_array_equal(command, state)  # the same floats, not just close
        want_enveloped += int(inside.clamped.sum())
        want_limited += int(rate.clamped.sum())
    assert (enveloped, limited) == (want_enveloped, want_limited)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 10).flatmap(lambda n: arrays(np.float64, (n, J), elements=st.floats(-0.3, 0.3))),
    arrays(np.int64, (J,), elements=st.integers(0, 6)),
    st.integers(1, 6),
)
def test_tracking_over_a_run_equals_tracking_cycle_by_cycle(
    errors: np.ndarray, streak: np.ndarray, cycles: int
) -> None:
    commanded = np.zeros_like(errors)
    got_streak, got_lost, worst = tracking_error_run(errors, commanded, 0.1, streak, cycles)
    lost = np.zeros(J, dtype=bool)
    for measured, command in zip(errors, commanded, strict=True):
        streak, now = tracking_error(measured, command, 0.1, streak, cycles)
        lost |= now
    np.testing.assert_array_equal(got_streak, streak)
    np.testing.assert_array_equal(got_lost, lost)
    assert worst == float(np.abs(errors).max())
