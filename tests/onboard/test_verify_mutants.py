"""The verifier's certificate and envelope checks at their edges, and its report.

Written to kill mutmut survivors of ``onboard/verify.py`` (``benchmarks/mutation.py``): a gait
exactly on the envelope or at the rate limit is accepted, one just past it is refused, and each
refusal names the field, the joint and what it reaches.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.verify import (
    VerifiedGaitReport,
    VerifyError,
    _check_claims,
    _check_limits,
    verify_gait_file,
)
from shared.gaiteval import GaitCoefficients, gait_bounds
from shared.gaitfile import Certificate, CheckResult, JointBounds, ReplayMetrics, parse_gait
from shared.gaitsig import sign_gait
from shared.minisign import Verified, generate_key, write_key_pair
from shared.robot import load_robot
from tests.certified import certify_by_hand

ROBOT = load_robot("eels")
PATH = Path("gait.json")


def _one_sine_each(offset: np.ndarray, amplitude: float, frequency: float) -> GaitCoefficients:
    n = ROBOT.n_joints
    return GaitCoefficients(
        offset, np.full((n, 1), amplitude), np.full((n, 1), frequency), np.zeros((n, 1))
    )


def _nudge(value: float, wanted: float, result: Callable[[float], float]) -> float:
    """``value`` moved by ulps until ``result(value) == wanted`` exactly (a few steps)."""
    for _ in range(64):
        got = result(value)
        if got == wanted:
            return value
        value = float(np.nextafter(value, math.inf if got < wanted else -math.inf))
    raise AssertionError(f"cannot reach {wanted!r} exactly")


SLACK = 1e-9  # onboard.verify's allowance for float noise: the last accepted excess


def _on_the_edge(side: str, excess: float) -> GaitCoefficients:
    """Every joint reaching exactly its envelope's end (one sine of 0.25 rad), or ``excess``
    past it, as the verifier computes both (``limit ∓ SLACK`` in floats)."""
    lower, upper = ROBOT.safe_position_limits()
    amplitude = 0.25
    offset = np.empty(ROBOT.n_joints)
    for j in range(ROBOT.n_joints):
        if side == "lower":
            wanted = lower[j] - excess
            offset[j] = _nudge(wanted + amplitude, wanted, lambda o: o - amplitude)
        else:
            wanted = upper[j] + excess
            offset[j] = _nudge(wanted - amplitude, wanted, lambda o: o + amplitude)
    return _one_sine_each(offset, amplitude, 0.5)


@pytest.mark.parametrize("excess", [0.0, SLACK])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_gait_exactly_on_the_envelope_is_accepted(side: str, excess: float) -> None:
    c = _on_the_edge(side, excess)
    bounds = gait_bounds(c)
    lower, upper = ROBOT.safe_position_limits()
    if side == "lower":
        assert np.all(bounds.lowest == lower - excess)
    else:
        assert np.all(bounds.highest == upper + excess)
    _check_limits(PATH, ROBOT, bounds)  # raises nothing


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_gait_a_micro_radian_past_the_envelope_is_refused(side: str) -> None:
    c = _on_the_edge(side, 0.0)
    shift = -1e-6 if side == "lower" else 1e-6
    past = GaitCoefficients(c.offset + shift, c.amplitude, c.frequency_hz, c.phase)
    twist = ROBOT.joints[0].kind == "twist"
    what = "twist" if twist else "position"
    name = ROBOT.joints[0].name
    with pytest.raises(
        VerifyError, match=rf"^gait\.json: {name} may reach \[.*\] rad, outside its {what} envelope"
    ):
        _check_limits(PATH, ROBOT, gait_bounds(past))


def test_a_twist_joint_is_named_as_twist() -> None:
    twist = [j.kind == "twist" for j in ROBOT.joints]
    assert any(twist) and not all(twist)
    lower, upper = ROBOT.safe_position_limits()
    offset = (lower + upper) / 2
    first_twist = twist.index(True)
    offset[first_twist] = upper[first_twist] + 0.1
    c = _one_sine_each(offset, 0.01, 0.5)
    name = ROBOT.joints[first_twist].name
    with pytest.raises(VerifyError, match=rf"{name} may reach .* outside its twist envelope"):
        _check_limits(PATH, ROBOT, gait_bounds(c))
    first_bend = twist.index(False)
    offset = (lower + upper) / 2
    offset[first_bend] = upper[first_bend] + 0.1
    c = _one_sine_each(offset, 0.01, 0.5)
    name = ROBOT.joints[first_bend].name
    with pytest.raises(VerifyError, match=rf"{name} may reach .* outside its position envelope"):
        _check_limits(PATH, ROBOT, gait_bounds(c))


@pytest.mark.parametrize("excess", [0.0, SLACK])
def test_a_gait_exactly_at_the_rate_limit_is_accepted(excess: float) -> None:
    rate = float(ROBOT.velocity_limits()[0])
    assert np.all(ROBOT.velocity_limits() == rate)
    frequency = 2.5  # so that the amplitude (≈ 0.32 rad) stays inside every envelope
    omega = 2 * math.pi * frequency
    amplitude = _nudge((rate + excess) / omega, rate + excess, lambda a: a * omega)
    n = ROBOT.n_joints
    c = GaitCoefficients(
        np.zeros(n), np.full((n, 1), amplitude), np.full((n, 1), frequency), np.zeros((n, 1))
    )
    bounds = gait_bounds(c)
    assert np.all(bounds.max_abs_velocity == rate + excess)
    _check_limits(PATH, ROBOT, bounds)
    fast = GaitCoefficients(c.offset, c.amplitude * (1 + 1e-6), c.frequency_hz, c.phase)
    with pytest.raises(VerifyError, match=r"may move at .* rad/s, over its set-point rate limit"):
        _check_limits(PATH, ROBOT, gait_bounds(fast))


def _certificate(bounds: np.ndarray) -> Certificate:
    return Certificate(
        certified_at="2026-12-15T00:00:00Z",
        code_version="test",
        bounds=tuple(
            JointBounds(
                joint=name,
                max_abs_position=float(p),
                max_abs_velocity=float(v),
                max_abs_acceleration=float(a),
            )
            for name, (p, v, a) in zip(ROBOT.joint_names, bounds, strict=True)
        ),
        checks=(CheckResult(name="x", passed=True, value=0.0, limit=1.0, margin=0.0, unit="rad"),),
        replay=ReplayMetrics(
            duration=1.0,
            distance=0.0,
            speed=0.0,
            lateral_divergence=0.0,
            peak_torque=0.0,
            max_tracking_error=0.0,
            guard_clamps=0,
        ),
    )


@pytest.mark.parametrize(
    ("field", "column"),
    [("max_abs_position", 0), ("max_abs_velocity", 1), ("max_abs_acceleration", 2)],
)
def test_an_understated_claim_names_its_field_and_joint(field: str, column: int) -> None:
    c = _one_sine_each(np.zeros(ROBOT.n_joints), 0.3, 0.5)
    derived = gait_bounds(c)
    exact = np.stack(
        [derived.max_abs_position, derived.max_abs_velocity, derived.max_abs_acceleration], 1
    )
    _check_claims(PATH, _certificate(exact), derived)  # equal claims are fine
    # ... and so is a claim short by exactly the float allowance.
    short = exact.copy()
    short[3, column] = _nudge(exact[3, column] - SLACK, exact[3, column], lambda x: x + SLACK)
    _check_claims(PATH, _certificate(short), derived)
    under = exact.copy()
    under[3, column] *= 1 - 1e-6
    joint = ROBOT.joint_names[3]
    with pytest.raises(
        VerifyError,
        match=rf"^gait\.json: certificate\.bounds\.3\.{field} claims .* for {joint}, the "
        "coefficients reach",
    ):
        _check_claims(PATH, _certificate(under), derived)


def test_the_report_lists_every_joint_with_its_bounds(example_gait_dict: dict[str, Any]) -> None:
    c = _one_sine_each(np.zeros(ROBOT.n_joints), 0.3, 0.5)
    bounds = gait_bounds(c)
    gait = parse_gait(json.dumps(example_gait_dict))
    report = VerifiedGaitReport(
        gait, Verified(key_id_hex="0123456789ABCDEF", trusted_comment=""), bounds
    )
    lines = report.summary().split("\n")
    assert lines[0].startswith(f"gait {gait.gait_id}: fourier, K = ")
    assert lines[0].endswith("command law position, signed by key 0123456789ABCDEF")
    assert lines[1].split() == ["joint", "max|φ|", "rad", "max|φ̇|", "rad/s", "max|φ̈|", "rad/s²"]
    assert len(lines) == 2 + ROBOT.n_joints
    first = lines[2].split()
    assert first[0] == ROBOT.joint_names[0]
    assert [float(x) for x in first[1:]] == pytest.approx(
        [bounds.max_abs_position[0], bounds.max_abs_velocity[0], bounds.max_abs_acceleration[0]],
        abs=1e-4,
    )


def test_refusals_of_a_signed_file_name_the_file(
    tmp_path: Path, example_gait_dict: dict[str, Any]
) -> None:
    """verify_gait_file passes the file's path to every check: each refusal starts with it."""
    key = generate_key()
    keys = tmp_path / "keys"
    write_key_pair(key, keys, "k")
    (keys / "k.key").unlink()
    data = certify_by_hand(example_gait_dict)
    under = json.loads(json.dumps(data))
    under["certificate"]["bounds"][0]["max_abs_velocity"] *= 0.5
    path = tmp_path / "under.json"
    path.write_text(json.dumps(under))
    sign_gait(path, key)
    with pytest.raises(VerifyError, match=rf"^{path}: certificate\.bounds\.0\.max_abs_velocity"):
        verify_gait_file(path, keys, ROBOT)
    wide = json.loads(json.dumps(data))
    wide["form"]["joints"][1]["offset"] = 1.39
    wide = certify_by_hand(wide)
    path = tmp_path / "wide.json"
    path.write_text(json.dumps(wide))
    sign_gait(path, key)
    with pytest.raises(VerifyError, match=rf"^{path}: {ROBOT.joint_names[1]} may reach"):
        verify_gait_file(path, keys, ROBOT)
