from __future__ import annotations

import math

import numpy as np
import pytest

from onboard.guards import (
    Envelope,
    envelope_guard,
    feedback_freshness,
    rate_limit_guard,
    rate_limit_ramp,
    reply_plausible,
    setpoint_guards,
    tracking_error,
    tracking_error_run,
    twist_windup,
)
from shared.robot import load_robot


@pytest.fixture
def envelope() -> Envelope:
    return Envelope.for_robot(load_robot("eels"))


def test_envelope_is_limits_less_margins_and_twist_inside_a_turn(envelope: Envelope) -> None:
    robot = load_robot("eels")
    assert envelope.upper[1] == pytest.approx(1.5 - robot.safety.position_margin)
    assert envelope.upper[0] <= 2 * math.pi - robot.safety.twist_margin
    assert np.all(envelope.lower == -envelope.upper)


def test_envelope_clamps_and_reports(envelope: Envelope) -> None:
    desired = np.zeros(20)
    desired[1], desired[5], desired[0] = 3.0, -2.0, 7.0
    result = envelope_guard(desired, envelope)
    assert result.command[1] == envelope.upper[1]
    assert result.command[5] == envelope.lower[5]
    assert result.command[0] == envelope.upper[0]
    assert np.flatnonzero(result.clamped).tolist() == [0, 1, 5]
    events = result.events(load_robot("eels").joint_names, desired)
    assert events[1] == f"envelope: bend_00 +3.0000 -> {envelope.upper[1]:+.4f}"
    untouched = envelope_guard(np.full(20, 0.1), envelope)
    assert not untouched.any_clamped


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_set_points_are_refused_not_clamped(envelope: Envelope, bad: float) -> None:
    desired = np.zeros(20)
    desired[3] = bad
    with pytest.raises(ValueError, match=r"joints \[3\]"):
        envelope_guard(desired, envelope)
    with pytest.raises(ValueError, match="NaN"):
        rate_limit_guard(np.zeros(20), desired, np.full(20, 5.0), 0.01)


def test_huge_finite_values_are_clamped_not_refused(envelope: Envelope) -> None:
    desired = np.full(20, 1e308)  # the sum overflows; every element is still finite
    assert np.all(envelope_guard(desired, envelope).command == envelope.upper)


def test_rate_limit(envelope: Envelope) -> None:
    previous = np.zeros(20)
    desired = np.linspace(-1, 1, 20)
    result = rate_limit_guard(previous, desired, np.full(20, 5.0), 0.01)
    assert np.max(np.abs(result.command - previous)) == pytest.approx(0.05)
    assert result.clamped.tolist() == (np.abs(desired) > 0.05).tolist()
    with pytest.raises(ValueError, match="dt"):
        rate_limit_guard(previous, desired, np.full(20, 5.0), 0.0)


def test_ramp_equals_the_iterated_guard() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        previous = rng.uniform(-1.4, 1.4, 20)
        desired = rng.uniform(-1.4, 1.4, 20)
        rates = rng.uniform(0.5, 10.0, 20)
        cycles = int(rng.integers(1, 12))
        ramp, clamped = rate_limit_ramp(previous, desired, rates, 0.01, cycles)
        state, count = previous, 0
        for k in range(cycles):
            step = rate_limit_guard(state, desired, rates, 0.01)
            state, count = step.command, count + int(step.clamped.sum())
            np.testing.assert_allclose(ramp[k], state, rtol=0, atol=1e-12)
        assert clamped == count
    with pytest.raises(ValueError, match="cycles"):
        rate_limit_ramp(previous, desired, rates, 0.01, 0)


def test_chain_never_leaves_the_envelope(envelope: Envelope) -> None:
    rng = np.random.default_rng(7)
    state = np.zeros(20)
    for _ in range(2000):
        desired = rng.uniform(-20, 20, 20)
        state, _, _ = setpoint_guards(state, desired, envelope, np.full(20, 5.0), 0.01)
        assert np.all(state >= envelope.lower)
        assert np.all(state <= envelope.upper)


def test_envelope_validation() -> None:
    with pytest.raises(ValueError, match="below"):
        Envelope(lower=np.array([1.0]), upper=np.array([0.0]))


def test_fault_guards() -> None:
    silent = np.zeros(3, dtype=np.int64)
    for _ in range(4):
        silent, stale = feedback_freshness(silent, np.array([True, False, False]), 5)
    assert silent.tolist() == [0, 4, 4] and not stale.any()
    silent, stale = feedback_freshness(silent, np.array([True, True, False]), 5)
    assert stale.tolist() == [False, False, True]
    # A cycle whose replies were not yet owed counts no silence, but a reply still resets it.
    silent, stale = feedback_freshness(
        np.array([0, 4, 4]), np.array([False, True, False]), 5, owed=False
    )
    assert silent.tolist() == [0, 0, 4] and not stale.any()

    streak = np.zeros(2, dtype=np.int64)
    for _ in range(9):
        streak, lost = tracking_error(np.array([0.0, 0.6]), np.zeros(2), 0.5, streak, 10)
    assert not lost.any()
    streak, lost = tracking_error(np.array([0.0, 0.6]), np.zeros(2), 0.5, streak, 10)
    assert lost.tolist() == [False, True]
    streak, _ = tracking_error(np.zeros(2), np.zeros(2), 0.5, streak, 10)
    assert streak.tolist() == [0, 0]  # a good cycle resets the streak

    limit = np.array([2 * math.pi - 0.25, np.inf])
    assert twist_windup(np.array([6.1, 100.0]), limit).tolist() == [True, False]
    lower, upper = np.full(2, -1.7), np.full(2, 1.7)
    assert reply_plausible(np.array([0.3, 2.0]), lower, upper).tolist() == [True, False]


def test_tracking_error_refuses_a_streak_length_below_one() -> None:
    """With cycles = 0 a joint within its limit would count as lost by one function and not by
    the other (found by mutation testing): both refuse it."""
    zeros = np.zeros(2)
    streak = np.zeros(2, dtype=np.int64)
    with pytest.raises(ValueError, match="cycles must be at least 1, got 0"):
        tracking_error(zeros, zeros, 0.1, streak, 0)
    with pytest.raises(ValueError, match="cycles must be at least 1, got 0"):
        tracking_error_run(np.zeros((3, 2)), np.zeros((3, 2)), 0.1, streak, 0)
