"""The tuned eq. 1 serpentoid baseline (studio.gaits.serpentoid_tune), on real replays."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shared.gaiteval import coefficients, gait_bounds, positions
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.cli.app import main
from studio.gaits.certify import bound_checks
from studio.gaits.search import FAILED
from studio.gaits.serpentoid_tune import (
    Eq1Parameters,
    eq1_gait,
    eq1_parameters,
    hand_made_parameters,
    parity_mask,
    project_into_limits,
    search_box,
    tune_serpentoid,
)
from studio.task.handmade import serpentoid_sidewinding_gait

SEELS = load_robot("seels")
EELS = load_robot("eels")
PARAMS = Eq1Parameters(
    beta_even=0.05, beta_odd=-0.1, a_even=0.3, a_odd=0.7, omega_s=0.9, omega_t=2.5, delta=1.2
)


def _by_hand(p: Eq1Parameters, n_joints: int, t: np.ndarray) -> np.ndarray:
    """Paper eq. 1, written out: (time, joint) rad."""
    out = np.empty((t.size, n_joints))
    for n in range(n_joints):
        if n % 2 == 0:
            out[:, n] = p.beta_even + p.a_even * np.sin(p.omega_s * n + p.omega_t * t)
        else:
            out[:, n] = p.beta_odd + p.a_odd * np.sin(p.omega_s * n + p.omega_t * t + p.delta)
    return out


@pytest.mark.parametrize("robot", [SEELS, EELS], ids=["seels", "eels"])
def test_eq1_gait_is_eq1_through_the_shared_evaluator(robot) -> None:  # type: ignore[no-untyped-def]
    gait = eq1_gait(robot, PARAMS)
    assert gait.certificate is None and gait.form.kind == "serpentoid"
    even, odd = gait.form.joints[0], gait.form.joints[1]
    assert (even.amplitude, even.offset, even.phase) == (0.3, 0.05, 0.0)
    assert (odd.amplitude, odd.offset, odd.phase) == (0.7, -0.1, 1.2)
    if robot is EELS:  # even = twist, odd = bend
        assert [robot.joints[n].kind for n in (0, 1)] == ["twist", "bend"]
    t = np.linspace(0.0, 9.0, 457)
    expected = _by_hand(PARAMS, robot.n_joints, t)
    np.testing.assert_allclose(positions(coefficients(gait), t), expected, atol=1e-12)
    # A δ outside (−π, π] is stored wrapped, and means the same wave.
    wrapped = eq1_gait(robot, replace(PARAMS, delta=1.2 - 2 * math.pi))
    np.testing.assert_allclose(positions(coefficients(wrapped), t), expected, atol=1e-12)
    assert eq1_parameters(gait, robot) == PARAMS


def test_the_hand_made_start_is_the_hand_made_sidewinder_on_seels() -> None:
    t = np.linspace(0.0, 6.0, 301)
    ours = positions(coefficients(eq1_gait(SEELS, hand_made_parameters(SEELS))), t)
    theirs = positions(coefficients(serpentoid_sidewinding_gait(SEELS)), t)
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_projection_keeps_every_point_of_the_box_inside_the_bounds() -> None:
    rng = np.random.default_rng(7)
    for robot in (SEELS, EELS):
        low, high = (b.as_array() for b in search_box(robot))
        assert low[2] == low[3] == 0.0 and high[4] == pytest.approx(math.pi)
        for _ in range(40):
            params = Eq1Parameters.from_array(rng.uniform(low, high))
            projected = project_into_limits(params, robot)
            assert all(c.passed for c in bound_checks(eq1_gait(robot, projected), robot))
            assert projected.a_even <= params.a_even and projected.a_odd <= params.a_odd
            assert (projected.omega_s, projected.omega_t) == (params.omega_s, params.omega_t)


def test_a_start_outside_the_limits_never_reaches_a_certified_output() -> None:
    # 1.4 rad at 1.5 Hz is 13 rad/s against a 5 rad/s limit, and 1.3 + 0.4 leaves the envelope.
    wild = Eq1Parameters(0.0, 0.4, 1.4, 1.3, 0.6, 2 * math.pi * 1.5, 0.9)
    with pytest.raises(ValueError, match="rate limit"):
        eq1_gait(SEELS, wild)  # no file, and so no certificate, for a wave too fast to ramp onto
    # Slow enough to make a file, but 0.4 + 1.3 rad leaves the ±1.4 rad envelope: refused.
    wide = replace(wild, omega_t=2.0, a_even=1.0)
    failed = [c.name for c in bound_checks(eq1_gait(SEELS, wide), SEELS) if not c.passed]
    assert failed == [f"position:{name}" for name in SEELS.joint_names[1::2]]
    result = tune_serpentoid(SEELS, start=wild, budget=4, duration=3.0, popsize=3)
    assert result.start_params.a_even < 0.5 and result.start_params.a_odd < 0.5
    assert all(c.passed for c in bound_checks(result.gait, SEELS))
    rates = gait_bounds(coefficients(result.gait)).max_abs_velocity
    assert np.all(rates <= SEELS.velocity_limits())
    if result.certification.passed:
        assert result.gait.certificate is not None
    else:
        assert result.gait.certificate is None and result.best.score == FAILED


def test_a_detuned_start_improves_on_a_small_budget() -> None:
    detuned = replace(hand_made_parameters(SEELS), a_odd=0.3, beta_odd=0.15)
    seen: list[tuple[int, float]] = []
    result = tune_serpentoid(
        SEELS,
        start=detuned,
        budget=25,
        duration=4.0,
        popsize=6,
        sigma=1.5,
        progress=lambda n, s: seen.append((n, s)),
    )
    assert result.evaluations <= 25 and seen == result.history[1:]
    assert result.best.score > result.start.score + 0.1  # m along the line, net of the cost
    assert result.certification.passed and result.gait.certificate is not None
    assert result.gait.gait_id == "seels-serpentoid-tuned"
    # What was certified is what was scored, and it is still eq. 1.
    assert result.gait.certificate.replay.distance == pytest.approx(result.best.distance)
    np.testing.assert_allclose(
        eq1_parameters(result.gait, SEELS).as_array(), result.params.as_array(), atol=1e-12
    )
    scores = [score for _, score in result.history]
    assert scores == sorted(scores)


def test_wrong_robots_joint_orders_and_parameters_are_refused() -> None:
    seels_gait = eq1_gait(SEELS, PARAMS)
    with pytest.raises(ValueError, match="not for eels"):
        eq1_parameters(seels_gait, EELS)
    with pytest.raises(ValueError, match="not for eels"):
        tune_serpentoid(EELS, start=seels_gait, budget=2, duration=1.0)
    joints = seels_gait.form.joints
    swapped = seels_gait.model_copy(
        update={"form": seels_gait.form.model_copy(update={"joints": joints[::-1]})}
    )
    with pytest.raises(ValueError, match="joint order"):
        eq1_parameters(swapped, SEELS)
    uneven = seels_gait.form.model_copy(
        update={"joints": (joints[0].model_copy(update={"amplitude": 0.2}), *joints[1:])}
    )
    with pytest.raises(ValueError, match="single wave per joint parity"):
        eq1_parameters(seels_gait.model_copy(update={"form": uneven}), SEELS)
    # A chain whose parities mix joint kinds (one assembly's joints swapped) has no eq. 1.
    mixed = SEELS.model_copy(
        update={"joints": (SEELS.joints[1], SEELS.joints[0], *SEELS.joints[2:])}
    )
    with pytest.raises(ValueError, match="one wave per parity"):
        parity_mask(mixed)
    with pytest.raises(ValueError, match="≥ 0"):
        replace(PARAMS, a_odd=-0.1)
    with pytest.raises(ValueError, match="finite"):
        replace(PARAMS, omega_t=math.nan)
    with pytest.raises(ValueError, match="budget"):
        tune_serpentoid(SEELS, budget=0)


def test_the_tune_command_writes_a_certified_serpentoid(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "tuned.json"
    argv = ["tune", "--robot", "seels", "--budget", "4", "--duration", "3", "--out", str(out)]
    assert main(argv) == 0
    gait = load_gait(out)
    assert gait.certificate is not None and gait.form.kind == "serpentoid"
    assert "wrote" in capsys.readouterr().out
    assert main(argv) == 2  # never overwrites
    assert "exists" in capsys.readouterr().err
