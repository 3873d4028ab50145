"""onboard.schedule: the ramps' windows, continuity and the rate budget they are given."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.schedule import (
    DONE,
    RAMP_IN,
    RAMP_OUT,
    RUNNING,
    PhaseStepper,
    RampWindows,
    ramp_duration,
    ramp_in_target,
    ramp_out_target,
    schedule_target,
)

KINDS = ["twist", "bend"] * 3


def test_bend_twist_chain_turns_twists_first_and_last() -> None:
    w = RampWindows.for_kinds(KINDS)
    phi, start = np.ones(6), np.zeros(6)
    quarter, _ = ramp_in_target(phi, np.zeros(6), start, 0.25, 1.0, w)
    assert quarter[0::2] == pytest.approx(0.5) and np.all(quarter[1::2] == 0.0)
    three_quarters, _ = ramp_in_target(phi, np.zeros(6), start, 0.75, 1.0, w)
    assert np.all(three_quarters[0::2] == 1.0) and three_quarters[1::2] == pytest.approx(0.5)
    out, _ = ramp_out_target(phi, np.zeros(6), 0.25, 1.0, w)
    assert np.all(out[0::2] == 1.0) and out[1::2] == pytest.approx(0.5)  # bends leave first


def test_one_kind_blends_every_joint_over_the_whole_ramp() -> None:
    w = RampWindows.for_kinds(["bend"] * 4)
    half, _ = ramp_in_target(np.ones(4), np.zeros(4), np.zeros(4), 0.5, 2.0, w)
    assert half == pytest.approx(np.full(4, 0.15625))  # s(0.25)


@pytest.mark.parametrize("kinds", [KINDS, ["bend"] * 6])
def test_ramps_are_c1_and_their_rate_is_the_derivative(kinds: list[str]) -> None:
    w = RampWindows.for_kinds(kinds)
    rng = np.random.default_rng(0)
    a, f, start = rng.uniform(0.2, 1.0, 6), rng.uniform(0.2, 1.0, 6), rng.uniform(-0.3, 0.3, 6)
    duration, dt = 2.0, 1e-5

    def gait(t: float) -> tuple[np.ndarray, np.ndarray]:
        return a * np.sin(2 * np.pi * f * t), a * 2 * np.pi * f * np.cos(2 * np.pi * f * t)

    for t in np.linspace(0.01, duration - 0.01, 37):
        here, rate = ramp_in_target(*gait(t), start, t, duration, w)
        later, _ = ramp_in_target(*gait(t + dt), start, t + dt, duration, w)
        np.testing.assert_allclose((later - here) / dt, rate, atol=1e-3)
        here, rate = ramp_out_target(*gait(t), t, duration, w)
        later, _ = ramp_out_target(*gait(t + dt), t + dt, duration, w)
        np.testing.assert_allclose((later - here) / dt, rate, atol=1e-3)
    end, _ = ramp_in_target(*gait(duration), start, duration, duration, w)
    np.testing.assert_allclose(end, gait(duration)[0])


def test_ramp_duration_keeps_the_blend_under_the_rate_limit() -> None:
    w = RampWindows.for_kinds(KINDS)
    distance, gait_rate, limit = np.full(6, 1.2), np.full(6, 2.0), np.full(6, 5.0)
    duration = ramp_duration(distance, gait_rate, limit, w.in_width)
    t = np.linspace(0.0, duration, 2001)
    worst = 0.0
    for tk in t:
        # The worst case: the gait moving at its full rate away from the start, at distance.
        phi = np.full(6, 1.2)
        _, rate = ramp_in_target(phi, gait_rate, np.zeros(6), tk, duration, w)
        worst = max(worst, float(np.abs(rate).max()))
    assert worst <= 5.0
    assert ramp_duration(distance, gait_rate, limit, w.in_width) > ramp_duration(
        distance, gait_rate, limit
    )  # half-width windows need a longer ramp
    with pytest.raises(ValueError, match="rate limit"):
        ramp_duration(distance, np.full(6, 5.0), limit)


def _phases(stepper: PhaseStepper, dt: float, stop_at: float | None = None) -> list[str]:
    phases, k = [], 0
    while True:
        t = k * dt
        stepper.step(t, stop=stop_at is not None and t >= stop_at and stepper.phase == RUNNING)
        if stepper.phase == DONE:
            return phases
        phases.append(stepper.phase)
        k += 1


def test_the_phase_stepper_runs_each_phase_for_its_time_from_the_cycle_it_began() -> None:
    phases = _phases(PhaseStepper(ramp_in=0.05, run_for=0.1, ramp_out=0.03), dt=0.01)
    assert phases == [RAMP_IN] * 5 + [RUNNING] * 10 + [RAMP_OUT] * 3
    # A ramp that is not a whole number of cycles: the next phase starts at the first cycle
    # past its end, and runs its full length from there; a zero-length ramp-out is one cycle
    # (the pose it ends on), as the executor commands it.
    phases = _phases(PhaseStepper(ramp_in=0.045, run_for=0.1, ramp_out=0.0), dt=0.01)
    assert phases == [RAMP_IN] * 5 + [RUNNING] * 10 + [RAMP_OUT]
    stopped = _phases(PhaseStepper(0.02, 10.0, 0.02), dt=0.01, stop_at=0.05)
    assert stopped == [RAMP_IN] * 2 + [RUNNING] * 3 + [RAMP_OUT] * 2
    stepper = PhaseStepper(0.02, 1.0, 0.02)
    assert not stepper.step(0.01) and stepper.step(0.02)
    assert stepper.t_ramp(0.05) == pytest.approx(0.03)


def test_the_schedule_target_is_the_ramps_and_the_gait() -> None:
    windows = RampWindows.for_kinds(["twist", "bend"])
    phi, phi_dot, start = np.array([0.4, -0.2]), np.array([1.0, 0.5]), np.array([0.1, 0.1])
    for phase, expected in (
        (RAMP_IN, ramp_in_target(phi, phi_dot, start, 0.3, 1.0, windows)),
        (RUNNING, (phi, phi_dot)),
        (RAMP_OUT, ramp_out_target(phi, phi_dot, 0.3, 2.0, windows)),
    ):
        got = schedule_target(phase, phi, phi_dot, start, 0.3, 1.0, 2.0, windows)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
    with pytest.raises(ValueError, match="no set-points"):
        schedule_target(DONE, phi, phi_dot, start, 0.3, 1.0, 2.0, windows)
