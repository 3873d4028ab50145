"""Annealed Chain Fitting: the backbone, the fit, the keyframe waves and the two failure detectors.

The detectors are checked on constructed trajectories whose windup and jumps are known, and on
the hand-made universal-joint gait (which has neither); ACF itself on SEELS (bend-bend: it
follows the backbone cleanly) and on EELS (bend-twist: whatever it winds up or jumps, the
reported events must be the detectors' own verdict on its arrays).
"""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np
import pytest

from shared.gaiteval import coefficients
from shared.gaitfile import check_gait_for_robot, dump_gait, parse_gait
from shared.kinematics import chain_points
from shared.robot import load_robot
from studio.gaits.acf import (
    ACFResult,
    BackboneWave,
    acf_gait,
    annealed_chain_fitting,
    fit_chain,
    keyframe_waves,
    sidewinding_backbone,
)
from studio.gaits.certify import certify
from studio.task.handmade import universal_joint_sidewinding
from studio.task.metrics import jump_events, windup_events

EELS = load_robot("eels")
SEELS = load_robot("seels")


@pytest.fixture(scope="module")
def eels_acf() -> ACFResult:
    return annealed_chain_fitting(EELS, keyframes=8, cycles=3.0)


def test_backbone_of_constant_curvature_is_a_circle() -> None:
    # A wavelength far longer than the curve and the lead of π/2: κ_h = 2 /m everywhere, no pitch.
    wave = BackboneWave(vertical_curvature=0.0, horizontal_curvature=2.0, wavelength=1e9)
    points = sidewinding_backbone(wave, length=2.0, samples=201)
    assert points.shape == (201, 3)
    np.testing.assert_allclose(points[0], 0.0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), 0.01, rtol=1e-4)
    # Turning about +z from +x: a circle of radius 1/κ about (0, 0.5, 0), in the ground plane.
    np.testing.assert_allclose(np.linalg.norm(points - [0.0, 0.5, 0.0], axis=1), 0.5, atol=1e-6)
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-12)


def test_backbone_defaults_are_the_hand_made_wave_and_repeat_every_period() -> None:
    wave = BackboneWave.for_robot(EELS)
    assert astuple(wave) == pytest.approx(astuple(BackboneWave()))
    assert wave.period == pytest.approx(2.0)
    np.testing.assert_allclose(
        sidewinding_backbone(wave, 0.3), sidewinding_backbone(wave, 0.3 + wave.period), atol=1e-9
    )
    assert not np.allclose(sidewinding_backbone(wave, 0.3), sidewinding_backbone(wave, 0.8))
    with pytest.raises(ValueError, match="wavelength"):
        BackboneWave(wavelength=0.0)


def test_fit_recovers_a_bend_bend_chain_from_its_own_shape() -> None:
    rng = np.random.default_rng(7)
    truth = rng.uniform(-0.6, 0.6, SEELS.n_joints)
    joints = chain_points(SEELS, truth[None, :])[0]
    # The chain's own polyline, sampled densely, as the curve.
    u = np.linspace(0.0, 1.0, 20, endpoint=False)[:, None, None]
    curve = (joints[:-1] + u * np.diff(joints, axis=0)).transpose(1, 0, 2).reshape(-1, 3)
    curve = np.concatenate([curve, joints[-1:]])
    fit = fit_chain(SEELS, curve)
    assert fit.residual < 1e-6
    assert fit.distances.shape == (SEELS.links.count + 1,)
    # A pitch-yaw joint points its link one way only within its limits: the angles are unique.
    np.testing.assert_allclose(fit.angles, truth, atol=1e-4)


def test_fit_refuses_malformed_input() -> None:
    with pytest.raises(ValueError, match="curve"):
        fit_chain(SEELS, np.zeros((10, 2)))
    with pytest.raises(ValueError, match="initial"):
        fit_chain(SEELS, sidewinding_backbone(), np.zeros(3))
    with pytest.raises(ValueError, match="one link"):
        fit_chain(SEELS, sidewinding_backbone(length=0.2))


def test_acf_on_the_bend_bend_chain_follows_the_backbone_without_windup_or_jumps() -> None:
    result = annealed_chain_fitting(SEELS, keyframes=8, cycles=2.0)
    assert result.residuals.max() < 1e-5  # m: every joint point on the curve
    assert result.windup.count == 0
    assert result.jumps.count == 0
    np.testing.assert_array_equal(result.winding, 0.0)
    # Roughly the hand-made gait's shape: pitch about 0.4 rad, yaw about 0.8 rad per assembly.
    pitch = [i for i, j in enumerate(SEELS.joints) if abs(j.axis[1]) > 0.5]
    yaw = [i for i, j in enumerate(SEELS.joints) if abs(j.axis[2]) > 0.5]
    assert 0.25 < np.abs(result.keyframe_q[:, pitch]).max() < 0.55
    assert 0.55 < np.abs(result.keyframe_q[:, yaw]).max() < 1.0
    # The fits repeat after one cycle, and the waves pass through the keyframes.
    np.testing.assert_allclose(result.keyframe_q[-1], result.keyframe_q[0], atol=1e-4)
    on_keyframes = np.isin(np.round(result.t, 6), np.round(result.keyframe_t[:-1], 6))
    np.testing.assert_allclose(result.q[on_keyframes], result.keyframe_q[:-1], atol=1e-9)


def test_windup_is_a_twist_reaching_its_stop_once_per_contact() -> None:
    t = np.arange(0.0, 4.0, 0.01)
    q = np.zeros((t.size, EELS.n_joints))
    lower, upper = EELS.position_limits()
    ramp, swing, bend = (EELS.joint_index(n) for n in ("twist_03", "twist_07", "bend_05"))
    q[:, ramp] = np.clip(3.0 * t, lower[ramp], upper[ramp])  # winds up and stays at +2π
    q[:, swing] = np.clip(7.0 * np.sin(math.pi * t), lower[swing], upper[swing])  # both stops
    q[:, bend] = np.clip(2.0 * np.sin(math.pi * t), lower[bend], upper[bend])  # not a twist
    found = windup_events(t, q, EELS, tolerance=0.01)
    stop = 2 * math.pi - 0.01
    first_ramp = t[np.argmax(3.0 * t >= stop)]
    swing_wave = 7.0 * np.sin(math.pi * t)
    at_top, at_bottom = swing_wave >= stop, swing_wave <= -stop
    starts = np.flatnonzero((at_top | at_bottom) & ~np.roll(at_top | at_bottom, 1))
    assert found.count == 1 + starts.size == 5
    assert ("twist_03", float(first_ramp)) in found.pairs
    swing_events = [e for e in found.events if e.name == "twist_07"]
    np.testing.assert_allclose([e.time for e in swing_events], t[starts])
    assert [e.limit for e in swing_events] == [2 * math.pi, -2 * math.pi] * 2
    assert set(found.joints) == {ramp, swing}
    assert list(found.times) == sorted(found.times)


def test_jumps_are_steps_the_rate_limit_forbids_including_an_assembly_mode_hop() -> None:
    times = np.arange(9) * 0.125  # s; 5 rad/s allows 0.625 rad between keyframes
    q = universal_joint_sidewinding(EELS)(times)
    assert jump_events(times, q, EELS).count == 0
    hopped = q.copy()
    a = EELS.joint_index("twist_02")
    hopped[5:, a] += math.pi  # the other assembly mode: twist + π, bend negated, ...
    hopped[5:, a + 1] *= -1.0
    hopped[5:, a + 2] -= math.pi  # ... and the next twist takes the half turn back
    np.testing.assert_allclose(chain_points(EELS, hopped), chain_points(EELS, q), atol=1e-12)
    step = EELS.joint_index("bend_07")
    hopped[3:, step] += 1.0
    found = jump_events(times, hopped, EELS)
    assert sorted(found.pairs) == sorted(
        [("bend_07", 0.25), ("twist_02", 0.5), ("bend_02", 0.5), ("twist_03", 0.5)]
    )
    for event in found.events:
        assert abs(event.value) > event.limit == pytest.approx(0.625)


def test_detectors_find_nothing_in_the_hand_made_universal_joint_gait() -> None:
    t = np.arange(0.0, 6.0, 0.01)  # three periods at the command rate
    q = universal_joint_sidewinding(EELS)(t)
    assert windup_events(t, q, EELS).count == 0
    assert jump_events(t, q, EELS).count == 0
    assert jump_events(t[::25], q[::25], EELS).count == 0  # 8 keyframes per period


def test_detectors_refuse_arrays_of_another_shape() -> None:
    with pytest.raises(ValueError, match="20"):
        windup_events(np.arange(3.0), np.zeros((3, 4)), EELS)
    with pytest.raises(ValueError, match="increase"):
        jump_events(np.zeros(3), np.zeros((3, EELS.n_joints)), EELS)


def test_acf_on_eels_reports_its_windup_and_jumps_consistently(eels_acf: ACFResult) -> None:
    r = eels_acf
    assert r.keyframe_t.shape == (9,)
    assert r.keyframe_q.shape == (9, EELS.n_joints)
    assert r.keyframe_t[-1] == pytest.approx(1.0 / r.frequency_hz)
    assert r.residuals.max() < 1e-4  # a twist-bend assembly reaches any direction too
    np.testing.assert_allclose(np.diff(r.t), 0.01)
    assert r.q.shape == (r.t.size, EELS.n_joints)
    lower, upper = EELS.position_limits()
    assert np.all((r.q >= lower) & (r.q <= upper))
    twist = np.array([j.kind == "twist" for j in EELS.joints])
    np.testing.assert_allclose(np.mod(r.winding / (2 * math.pi) + 0.5, 1.0), 0.5, atol=1e-12)
    np.testing.assert_array_equal(r.winding[~twist], 0.0)
    # The head is pinned to the curve's frame, so the first twist turns once per cycle.
    assert abs(r.winding[0]) == pytest.approx(2 * math.pi)
    assert r.windup == windup_events(r.t, r.q, EELS, tolerance=0.01)
    assert r.jumps == jump_events(r.keyframe_t, r.keyframe_q, EELS)
    assert r.windup.count == len(r.windup.pairs) == r.windup.joints.size
    for event in r.windup.events:
        assert EELS.joints[event.joint].kind == "twist"
        assert abs(event.value) >= 2 * math.pi - 0.01
    for event in r.jumps.events:
        assert abs(event.value) > event.limit


def test_acf_warm_started_past_one_cycle_runs_into_the_twist_stops() -> None:
    r = annealed_chain_fitting(EELS, keyframes=8, cycles=2.0, keyframe_cycles=2)
    assert r.keyframe_t.shape == (17,)
    assert r.keyframes_per_cycle == 8
    twist = np.array([j.kind == "twist" for j in EELS.joints])
    at_stop = np.abs(r.keyframe_q[:, twist]) >= 2 * math.pi - 1e-9
    assert at_stop.any()
    # Held at a stop, the chain no longer reaches the curve: the fit fails there ...
    worst = int(np.argmax(r.residuals))
    assert r.residuals[worst] > 1e-3
    assert at_stop[worst].any()
    # ... and after it the solver hops to another assembly mode further down the chain.
    assert {e.name for e in r.jumps.events} - {"twist_00"}
    assert r.jumps == jump_events(r.keyframe_t, r.keyframe_q, EELS)
    assert r.windup == windup_events(r.t, r.q, EELS, tolerance=0.01)


def test_keyframe_waves_interpolate_linearly_or_by_spline_through_the_keyframes(
    eels_acf: ACFResult,
) -> None:
    r = eels_acf
    inside = r.keyframe_t[:-1]
    for how in ("cubic", "linear"):
        q, winding = keyframe_waves(r.keyframe_t, r.keyframe_q, EELS, inside, how)
        np.testing.assert_array_equal(winding, r.winding)
        free = np.abs(r.keyframe_q[:-1]) < 2 * math.pi - 1e-9
        np.testing.assert_allclose(q[free], r.keyframe_q[:-1][free], atol=1e-9)
    with pytest.raises(ValueError, match="interpolation"):
        keyframe_waves(r.keyframe_t, r.keyframe_q, EELS, inside, "nearest")  # type: ignore[arg-type]


def test_acf_gait_is_a_periodic_fourier_gait_of_the_robot(eels_acf: ACFResult) -> None:
    gait = acf_gait(EELS, eels_acf, k=3)
    check_gait_for_robot(gait, EELS)
    assert gait.joint_names == EELS.joint_names
    assert gait.certificate is None
    assert gait.duration == "periodic"
    assert parse_gait(dump_gait(gait)) == gait
    assert "Annealed Chain Fitting" in gait.provenance.note
    c = coefficients(gait)
    moving = c.amplitude > 0.0
    harmonics = c.frequency_hz[moving] / eels_acf.frequency_hz
    np.testing.assert_allclose(harmonics, np.round(harmonics), atol=1e-5)
    assert (moving.sum(axis=1) <= 3).all()
    with pytest.raises(ValueError, match="joints"):
        acf_gait(SEELS, eels_acf)


def test_acf_gait_goes_through_certification(eels_acf: ACFResult) -> None:
    result = certify(acf_gait(EELS, eels_acf), EELS, replay_duration=10.0)
    # Passing or refused, the verdict comes with its checks and, refused, its reasons.
    assert result.checks
    assert result.passed or result.reasons
