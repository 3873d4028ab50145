"""Tests written to kill mutmut survivors in ``onboard/guards.py`` (benchmarks/mutation.py).

Each group pins a documented behaviour the older tests left loose: errors that name the
argument at fault, the boundaries of every comparison (a value equal to a limit is allowed
or not as the docstrings say), the guard names the clamp events carry, and the shape and
dtype of the masks the fault guards return.  Survivors that no input can tell from the
original are argued in ``benchmarks/mutation_equivalent_guards.toml``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from onboard.guards import (
    Envelope,
    envelope_guard,
    rate_limit_guard,
    rate_limit_ramp,
    reply_plausible,
    setpoint_guards_track,
    tracking_error,
    tracking_error_run,
    twist_windup,
)

J = 3
RATES = np.full(J, 5.0)  # rad/s
DT = 0.01  # s
ENVELOPE = Envelope(lower=np.full(J, -1.0), upper=np.full(J, 1.0))


def with_nan_at(joint: int) -> np.ndarray:
    values = np.zeros(J)
    values[joint] = math.nan
    return values


def assert_refused_naming(argument: str, call: Callable[[], object]) -> None:
    """``call`` raises ValueError whose message opens with the offending argument's name."""
    with pytest.raises(ValueError, match=rf"^{argument} holds NaN or inf at joints"):
        call()


# --- Envelope construction ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("lower", "upper"),
    [
        (np.zeros(2), np.ones(1)),  # broadcastable, but not one joint per entry
        (np.zeros(2), np.ones(3)),
        (np.zeros((2, 2)), np.ones((2, 2))),  # one shape, but not (joint,)
    ],
    ids=["2-vs-1", "2-vs-3", "2d"],
)
def test_envelope_refuses_bounds_that_are_not_joint_vectors_of_one_shape(
    lower: np.ndarray, upper: np.ndarray
) -> None:
    with pytest.raises(ValueError, match=r"^envelope lower and upper must be \(joint,\) arrays"):
        Envelope(lower=lower, upper=upper)


def test_envelope_refuses_a_joint_whose_lower_bound_equals_its_upper() -> None:
    with pytest.raises(ValueError, match=r"^envelope lower must be below upper"):
        Envelope(lower=np.array([-1.0, 0.5]), upper=np.array([1.0, 0.5]))


def test_envelope_accepts_lower_strictly_below_upper() -> None:
    envelope = Envelope(lower=np.array([-1.0, 0.5]), upper=np.array([1.0, 0.5000001]))
    assert envelope.lower.shape == envelope.upper.shape == (2,)


# --- non-finite set-points are refused, naming the argument ----------------------------------


def test_envelope_guard_names_desired_when_it_holds_nan() -> None:
    assert_refused_naming("desired", lambda: envelope_guard(with_nan_at(1), ENVELOPE))


def test_rate_limit_guard_names_the_argument_that_holds_nan() -> None:
    assert_refused_naming(
        "desired", lambda: rate_limit_guard(np.zeros(J), with_nan_at(2), RATES, DT)
    )
    assert_refused_naming(
        "previous", lambda: rate_limit_guard(with_nan_at(0), np.zeros(J), RATES, DT)
    )


def test_rate_limit_ramp_names_the_argument_that_holds_nan() -> None:
    assert_refused_naming(
        "desired", lambda: rate_limit_ramp(np.zeros(J), with_nan_at(2), RATES, DT, 4)
    )
    assert_refused_naming(
        "previous", lambda: rate_limit_ramp(with_nan_at(0), np.zeros(J), RATES, DT, 4)
    )


def test_setpoint_guards_track_names_previous_when_it_holds_nan() -> None:
    targets = np.zeros((4, J))
    assert_refused_naming(
        "previous",
        lambda: setpoint_guards_track(with_nan_at(1), targets, ENVELOPE, RATES, DT),
    )


# --- dt must be strictly positive ---------------------------------------------------------


@pytest.mark.parametrize("dt", [0.0, -0.01])
def test_rate_limit_ramp_refuses_a_dt_that_is_not_positive(dt: float) -> None:
    with pytest.raises(ValueError, match="dt must be positive"):
        rate_limit_ramp(np.zeros(J), np.ones(J), RATES, dt, 4)


@pytest.mark.parametrize("dt", [0.0, -0.01])
def test_setpoint_guards_track_refuses_a_dt_that_is_not_positive(dt: float) -> None:
    with pytest.raises(ValueError, match="dt must be positive"):
        setpoint_guards_track(np.zeros(J), np.ones((4, J)), ENVELOPE, RATES, dt)


# --- clamp events name the guard ----------------------------------------------------------


def test_rate_limit_clamp_events_name_the_rate_limit_guard() -> None:
    desired = np.array([0.0, 0.5, -0.5])
    result = rate_limit_guard(np.zeros(J), desired, RATES, DT)
    events = result.events(("a", "b", "c"), desired)
    assert len(events) == 2
    assert all(event.startswith("rate_limit: ") for event in events), events
    assert events[0].split()[1] == "b"


# --- tracking error: "more than limit" ------------------------------------------------------


def test_tracking_error_at_exactly_the_limit_is_within_it() -> None:
    commanded = np.array([0.25, 0.25, 0.25])
    measured = np.array([0.75, -0.25, 0.25])  # |error| = 0.5, 0.5, 0 (exact in binary)
    streak, lost = tracking_error(measured, commanded, 0.5, np.full(J, 3, dtype=np.int64), 1)
    assert streak.tolist() == [0, 0, 0]
    assert not lost.any()


def test_tracking_error_measures_the_difference_from_the_command() -> None:
    # Far from zero but exactly on the command: no error at all.
    on_command = np.array([0.4, -0.4, 1.0])
    streak, lost = tracking_error(on_command, on_command, 0.5, np.zeros(J, dtype=np.int64), 1)
    assert streak.tolist() == [0, 0, 0]
    assert not lost.any()


def assert_run_equals_cycle_by_cycle(
    measured: np.ndarray, commanded: np.ndarray, limit: float, streak: np.ndarray, cycles: int
) -> None:
    run_streak, run_lost, worst = tracking_error_run(measured, commanded, limit, streak, cycles)
    state, lost = streak, np.zeros(streak.shape, dtype=bool)
    for k in range(measured.shape[0]):
        state, now = tracking_error(measured[k], commanded[k], limit, state, cycles)
        lost = lost | now
    assert run_streak.shape == state.shape and run_streak.dtype == state.dtype
    assert run_streak.tolist() == state.tolist()
    assert run_lost.shape == lost.shape and run_lost.dtype == np.bool_
    assert run_lost.tolist() == lost.tolist()
    assert worst == float(np.abs(measured - commanded).max())


def test_tracking_error_run_within_the_limit_resets_streaks_to_a_joint_vector() -> None:
    commanded = np.full((4, J), 0.4)
    measured = commanded + np.array([0.0, 0.25, -0.25])
    carried = np.array([0, 2, 7], dtype=np.int64)
    assert_run_equals_cycle_by_cycle(measured, commanded, 0.5, carried, 3)
    _, _, worst = tracking_error_run(measured, commanded, 0.5, carried, 3)
    assert worst == 0.25


def test_tracking_error_run_on_command_far_from_zero_has_no_error() -> None:
    commanded = np.full((4, J), 0.4)
    streak, lost, worst = tracking_error_run(
        commanded, commanded, 0.5, np.zeros(J, dtype=np.int64), 1
    )
    assert worst == 0.0
    assert streak.tolist() == [0, 0, 0]
    assert not lost.any()


def test_tracking_error_run_counts_exactly_the_limit_as_within_it() -> None:
    # Joint 0 is over the limit (so the run does the full count); joint 1 sits exactly on it.
    commanded = np.zeros((4, J))
    measured = np.tile(np.array([0.75, 0.5, 0.0]), (4, 1))
    carried = np.array([1, 5, 0], dtype=np.int64)
    assert_run_equals_cycle_by_cycle(measured, commanded, 0.5, carried, 3)
    streak, lost, _ = tracking_error_run(measured, commanded, 0.5, carried, 3)
    assert streak.tolist() == [5, 0, 0]
    assert lost.tolist() == [True, False, False]


# --- twist windup: "beyond" the limit -----------------------------------------------------


def test_twist_at_exactly_the_limit_is_not_windup() -> None:
    limit = np.full(4, 2 * math.pi - 0.25)
    measured = np.array([limit[0], -limit[0], np.nextafter(limit[0], np.inf), 0.0])
    assert twist_windup(measured, limit).tolist() == [False, False, True, False]


# --- reply plausibility: the widened stops themselves are plausible ---------------------------


def test_reply_exactly_on_either_widened_stop_is_plausible() -> None:
    lower, upper = np.full(4, -1.7), np.full(4, 1.7)
    position = np.array([-1.7, 1.7, np.nextafter(-1.7, -np.inf), np.nextafter(1.7, np.inf)])
    assert reply_plausible(position, lower, upper).tolist() == [True, True, False, False]
