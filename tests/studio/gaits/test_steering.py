"""studio.gaits.steering and the steered replay: u = 0 is the gait as it is, a constant u turns
the robot as calibrated, a non-monotone family is refused, the heading hold steers onto a turned
line, and certification covers the worst steering patterns."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from shared.gaitfile import GaitFile, load_gait
from shared.robot import load_robot
from studio.cli.app import main as studio_main
from studio.errors import StudioError
from studio.gaits.certify import certify, worst_patterns
from studio.gaits.mirror import mirror_image
from studio.gaits.steering import FIX_TIME_CONSTANT, add_steering, tapers, time_scaled
from studio.sim.line import run_on_line
from studio.sim.replay import SteeringRun, replay_gait

ROOT = Path(__file__).resolve().parents[3]
EELS = load_robot("eels")
GAIT = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json")


def _steered(**overrides: object) -> GaitFile:
    offsets, positive, negative = tapers(tuple(j.kind for j in EELS.joints), "shrink")
    values: dict[str, object] = {
        "shape": "amplitude_taper",
        "offset_taper": tuple(float(x) for x in offsets),
        "taper_positive": tuple(float(x) for x in positive),
        "taper_negative": tuple(float(x) for x in negative),
        "u_max": 0.3,
        "u_rate_max": 0.05,
        "u_accel_max": 0.1,
        "kp": 4.63,
        "ki": 0.465,
        "period": 1.106,
        "travel_angle": math.radians(-91.8),
        "line_heading": -math.pi / 2,
    } | overrides
    data = GAIT.model_dump() | {"schema_version": 2, "steering": values, "certificate": None}
    return GaitFile.model_validate(data)


def test_u_zero_is_the_gait_as_it_is() -> None:
    plain = replay_gait(GAIT, EELS, duration=2.0)
    steered = replay_gait(
        _steered(), EELS, duration=2.0, steering=SteeringRun(request=lambda t: 0.0)
    )
    np.testing.assert_array_equal(plain.setpoint, steered.setpoint)
    assert plain.steering is None and steered.steering is not None


def test_a_replay_cannot_steer_a_gait_without_a_block() -> None:
    with pytest.raises(ValueError, match="no steering block"):
        replay_gait(GAIT, EELS, duration=1.0, steering=SteeringRun())


def test_time_scaling_slows_every_sine() -> None:
    slow = time_scaled(GAIT, 0.5)
    fast = [c.frequency_hz for j in GAIT.form.joints for c in j.components]  # type: ignore[union-attr]
    half = [c.frequency_hz for j in slow.form.joints for c in j.components]  # type: ignore[union-attr]
    assert half == pytest.approx([f / 2 for f in fast]) and slow.certificate is None


def test_calibration_measures_a_monotone_turn_and_gains_follow_it() -> None:
    steered, calibration, factor = add_steering(GAIT, EELS, shape="shrink", duration=8.0)
    rates = [p.turn_rate for p in calibration.points]
    assert all(b > a for a, b in itertools.pairwise(rates))
    assert calibration.slope > 0 and factor == 1.0
    block = steered.steering
    assert block is not None and steered.schema_version == 2 and steered.certificate is None
    # The loop's time constant is 1.5 gait periods at the calibrated slope.
    assert block.kp * calibration.slope * 1.5 * block.period == pytest.approx(1.0)
    assert math.degrees(block.travel_angle) == pytest.approx(-92, abs=3)
    # The ramp-in carries the sidewinder off broadside, to its right (travel ≈ −92°).
    assert block.ramp_in_displacement == calibration.ramp_in_displacement
    assert block.dead_reckoning and block.fix_time_constant == FIX_TIME_CONSTANT  # > 0
    along, left = calibration.ramp_in_displacement
    assert left < -0.2 and abs(along) < abs(left)
    # start_error: what the controller sees when RUNNING begins, steered by this very block
    # on the gait's own line (what the executor chooses among starts by).
    replay = replay_gait(steered, EELS, duration=block.period, steering=SteeringRun())
    first = int(np.flatnonzero(replay.phase == "RUNNING")[0])
    assert replay.heading_error is not None
    assert block.start_error == pytest.approx(float(replay.heading_error[first]), abs=1e-12)
    assert 0.0 < abs(block.start_error) < math.radians(30.0)


def test_a_family_that_does_not_turn_monotonically_is_refused() -> None:
    learned = load_gait(ROOT / "gaits/eels-learned-fourier-k4h.json")
    with pytest.raises(StudioError, match="not monotone"):
        add_steering(learned, EELS, shape="shrink", duration=20.0)


def test_the_heading_hold_steers_onto_a_turned_line() -> None:
    gait = _steered()
    offset = math.radians(-10.0)
    free = run_on_line(gait, EELS, False, offset, duration=12.0)
    held = run_on_line(gait, EELS, True, offset, duration=12.0)
    assert held.lateral_max < free.lateral_max
    assert held.u_max_used > 0.1


def test_reckoning_from_arming_wins_back_the_offset_the_ramp_in_and_the_turn_gathered() -> None:
    """The committed steered EELS gait (its block has no ramp-in displacement: reckoning from
    RUNNING, the line through the robot's place then) against the same block given the one
    ``add_steering`` calibrates, on a line 15° to the right in the nominal model: the same
    turn onto the line, but the offset it gathered is seen and steered back."""
    steered = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json")
    block = steered.steering
    assert block is not None and block.ramp_in_displacement is None and block.dead_reckoning
    _, calibration, _ = add_steering(GAIT, EELS, duration=8.0)
    from_arming = steered.model_copy(
        update={
            "steering": block.model_copy(
                update={"ramp_in_displacement": calibration.ramp_in_displacement}
            )
        }
    )
    line = math.radians(-15.0)
    late = run_on_line(steered, EELS, True, line, duration=20.0)
    armed = run_on_line(from_arming, EELS, True, line, duration=20.0)
    assert abs(late.lateral_final) > 0.45  # the offset stays: the reckoned line moved with it
    assert abs(armed.lateral_final) < 0.5 * abs(late.lateral_final)
    assert armed.distance == pytest.approx(late.distance, rel=0.01)


def test_worst_patterns_reach_full_authority_both_ways() -> None:
    block = _steered().steering
    assert block is not None
    patterns = worst_patterns(block, 30.0)
    t = np.linspace(0, 30, 3001)
    reversing = np.array([patterns["reversing"](x) for x in t])
    assert reversing.max() == block.u_max and reversing.min() == -block.u_max
    assert patterns["u=+max"](3.0) == block.u_max and patterns["u=-max"](3.0) == -block.u_max


def test_certification_runs_the_worst_patterns_and_claims_the_steered_bounds() -> None:
    gait = _steered()
    short = gait.model_copy(update={"duration": 6.0})
    result = certify(GaitFile.model_validate(short.model_dump()), EELS)
    names = [c.name for c in result.checks]
    for pattern in ("u=+max", "u=-max", "reversing"):
        assert f"steering {pattern}:replay:guard_clamps" in names
    assert result.passed, result.reasons
    assert result.gait.certificate is not None


def test_an_envelope_past_the_rate_limit_is_refused() -> None:
    s = tuple(float(x) for x in tapers(tuple(j.kind for j in EELS.joints), "symmetric")[1])
    gait = _steered(taper_positive=s, taper_negative=s).model_copy(update={"duration": 6.0})
    result = certify(GaitFile.model_validate(gait.model_dump()), EELS)
    assert not result.passed
    assert any("velocity" in reason for reason in result.reasons)


def test_a_given_taper_lands_on_the_steered_bends_head_to_tail() -> None:
    """``tapers(values=…)``: one value per chosen bend, in chain order, nothing on the other
    joints; the shrink shape splits it by sign as it does the linear one; a taper that does
    not fit the bends, or leaves ±1, is refused."""
    seels = load_robot("seels")
    kinds = tuple(j.kind for j in seels.joints)
    yaw = tuple(j.axis == (0.0, 0.0, 1.0) for j in seels.joints)
    rows = [j for j, chosen in enumerate(yaw) if chosen]
    step = [-1.0] * (len(rows) // 2) + [1.0] * (len(rows) - len(rows) // 2)
    offsets, positive, negative = tapers(kinds, "offset", yaw, step)
    np.testing.assert_array_equal(offsets[rows], step)
    assert not np.any(np.delete(offsets, rows)) and not np.any(positive) and not np.any(negative)
    linear = tapers(kinds, "offset", yaw)[0]
    np.testing.assert_array_equal(tapers(kinds, "offset", yaw, list(linear[rows]))[0], linear)
    _, positive, negative = tapers(kinds, "shrink", yaw, step)
    np.testing.assert_array_equal(positive[rows], np.minimum(step, 0.0))
    np.testing.assert_array_equal(negative[rows], np.maximum(step, 0.0))
    with pytest.raises(StudioError, match=f"2 values for {len(rows)} steered bends"):
        tapers(kinds, "offset", yaw, [1.0, -1.0])
    with pytest.raises(StudioError, match="within ±1"):
        tapers(kinds, "offset", yaw, [1.5] * len(rows))


def test_steer_refuses_a_taper_that_does_not_fit_before_writing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "steered.json"
    gait = ROOT / "studio/zoo/gaits/seels-straight-k2h-cma.json"
    argv = ["steer", str(gait), "--robot", "seels", "--axis", "z", "--out", str(out)]
    assert studio_main([*argv, "--taper", "1,-1"]) != 0
    assert "2 values for 10 steered bends" in capsys.readouterr().err and not out.exists()
    with pytest.raises(SystemExit):
        studio_main([*argv, "--taper", "1,up"])
    assert "comma-separated numbers" in capsys.readouterr().err


def test_add_steering_refuses_a_fix_time_constant_it_cannot_use_before_calibrating() -> None:
    """Refused before any replay: a negative time constant, or one without dead reckoning
    (the fixes would have no reckoned position to correct)."""
    gait, robot = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json"), load_robot("eels")
    with pytest.raises(StudioError, match="needs dead reckoning"):
        add_steering(gait, robot, dead_reckoning=False, fix_time_constant=2.0)
    with pytest.raises(StudioError, match="must be ≥ 0 s"):
        add_steering(gait, robot, fix_time_constant=-1.0)


def test_add_steering_calibrates_the_taper_it_is_given() -> None:
    """A step taper (−1 on the head's half of the bends, +1 on the tail's) instead of the
    linear one: the block carries it (mirrored as a whole if its turn falls with u) and its
    calibration is that of the step, which turns harder than the linear taper at the same u."""
    kinds = tuple(j.kind for j in EELS.joints)
    bends = sum(kind == "bend" for kind in kinds)
    step = [-1.0] * (bends // 2) + [1.0] * (bends - bends // 2)
    stepped, calibration, _ = add_steering(GAIT, EELS, u_max=0.1, duration=6.0, taper=step)
    block = stepped.steering
    assert block is not None
    want, got = tapers(kinds, "offset", None, step)[0], np.asarray(block.offset_taper)
    assert np.array_equal(got, want) or np.array_equal(got, -want)
    assert calibration.slope > 0  # mirrored where needed: u > 0 turns counter-clockwise
    _, linear, _ = add_steering(GAIT, EELS, u_max=0.1, duration=6.0)
    assert calibration.slope > 1.5 * linear.slope


def test_steer_mirror_writes_beside_the_gait_and_never_over_a_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--mirror`` steers the gait's mirror image into GAIT-mirror-steer.json by default; an
    existing file there is refused before anything is calibrated."""
    gait = tmp_path / "g.json"
    gait.write_bytes((ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json").read_bytes())
    taken = tmp_path / "g-mirror-steer.json"
    taken.write_text("keep")
    assert studio_main(["steer", str(gait), "--robot", "eels", "--mirror"]) != 0
    err = capsys.readouterr().err
    assert "g-mirror-steer.json exists" in err and taken.read_text() == "keep"


def test_a_family_that_turns_one_way_at_every_u_is_refused() -> None:
    # The mirror image of the rate feed-forward K = 2 fit turns right at every u of its range.
    fit = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k2h-ff.json")
    with pytest.raises(StudioError, match="same way"):
        add_steering(mirror_image(fit, EELS), EELS, u_max=0.1, duration=8.0)
