"""A gait scored steered in drawn worlds (studio.gaits.steered_score) and the search that uses it
(``search --steered-worlds``), on real replays."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.imu import ImuErrors
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.cli import gait as cli_gait
from studio.cli.app import main
from studio.errors import ConfigError
from studio.gaits import steered_score as module
from studio.gaits.certify import steering_checks
from studio.gaits.mirror import mirror_image
from studio.gaits.search import SearchSettings, search
from studio.gaits.steered_score import (
    BAR_DISTANCE,
    BAR_LATERAL,
    DISTANCE_FREE,
    DISTANCE_WEIGHT,
    KEPT_BONUS,
    LATERAL_FREE,
    NOT_CERTIFIABLE,
    NOT_STEERABLE,
    BlockOptions,
    Reference,
    drawn_worlds,
    policy_reference,
    steered_score,
)
from studio.gaits.steering import add_steering
from studio.sim.line import run_on_line
from studio.sim.physics import FRICTION_SPAN, MASS_SPAN
from studio.sim.replay import LINE_YAW_OFFSET, line_coordinates

EELS = load_robot("eels")
SEARCHED = "studio/zoo/gaits/eels-smooth-k4h-cma.json"  # a formula `steer` gives a block


def test_the_worlds_put_one_line_in_each_slice_of_the_span_and_repeat_by_seed() -> None:
    worlds = drawn_worlds(6, 7, (-15.0, 15.0))
    for index, world in enumerate(worlds):
        yaw = math.degrees(world.line_offset)
        assert -15.0 + 5.0 * index <= yaw <= -15.0 + 5.0 * (index + 1)
        assert FRICTION_SPAN[0] <= world.variant.friction <= FRICTION_SPAN[1]
        assert MASS_SPAN[0] <= world.variant.mass_scale <= MASS_SPAN[1]
    assert [world.imu_seed for world in worlds] == list(range(100, 106))
    assert drawn_worlds(6, 7, (-15.0, 15.0)) == worlds
    other = drawn_worlds(6, 8, (-15.0, 15.0))
    assert [w.variant.friction for w in other] != [w.variant.friction for w in worlds]
    assert all(-15.0 <= math.degrees(w.line_offset) <= 0.0 for w in drawn_worlds(4, 7, (-15, 0)))
    with pytest.raises(ConfigError):
        drawn_worlds(0, 7, (-15.0, 15.0))
    with pytest.raises(ConfigError):
        drawn_worlds(2, 7, (5.0, -5.0))


def test_capsule_worlds_follow_the_plain_ones_which_they_leave_as_they_were() -> None:
    plain = drawn_worlds(4, 7, (-15.0, 15.0))
    both = drawn_worlds(4, 7, (-15.0, 15.0), capsule_worlds=3)
    assert both[:4] == plain and all(w.variant.capsules == "overlap" for w in plain)
    extra = both[4:]
    assert [w.variant.capsules for w in extra] == ["link"] * 3
    for slot, world in enumerate(extra):  # their own slices of the span
        assert -15.0 + 10.0 * slot <= math.degrees(world.line_offset) <= -15.0 + 10.0 * (slot + 1)
    assert [w.imu_seed for w in both] == list(range(100, 107))
    assert len({w.variant.friction for w in both}) == 7  # drawn on, not repeated
    with pytest.raises(ConfigError):
        drawn_worlds(4, 7, (-15.0, 15.0), capsule_worlds=-1)
    with pytest.raises(ConfigError, match="needs steered_worlds"):
        SearchSettings(capsule_worlds=2, reference=Reference(1.0, 1.0))


def test_block_options_steer_a_gait_that_steers_defaults_refuse(repo: Path) -> None:
    seels = load_robot("seels")
    gait = load_gait(repo / "studio/zoo/gaits/seels-straight-k2h-cma.json")
    worlds, reference = drawn_worlds(1, 0, (0.0, 0.0)), Reference(1.0, 1.0)
    refused = steered_score(gait, True, seels, worlds, reference, 1.0)
    assert refused.score == NOT_STEERABLE and "not monotone" in (refused.reason or "")
    yaw = BlockOptions(axis="z", u_max=0.13)  # as steer --axis z --u-max 0.13 gives it
    held = steered_score(gait, True, seels, worlds, reference, 1.0, yaw)
    assert held.reason is None and held.score > NOT_STEERABLE and len(held.rows) == 1
    steered, _, _ = add_steering(gait, seels, u_max=0.13, axis="z")
    run = run_on_line(
        steered,
        seels,
        True,
        worlds[0].line_offset,
        worlds[0].variant,
        1.0,
        imu=ImuErrors(seed=worlds[0].imu_seed),
    )
    assert held.rows[0][0] == run.lateral_max  # the run scored is that block's
    with pytest.raises(ConfigError):
        BlockOptions(u_max=0.0)


def test_a_certified_block_scores_a_refused_envelope_as_not_steerable(repo: Path) -> None:
    gait = load_gait(repo / SEARCHED)
    worlds, reference = drawn_worlds(1, 0, (0.0, 0.0)), Reference(1.0, 1.0)
    wide = BlockOptions(u_max=0.3)  # twice steer's default: u = -max loses tracking in 2 s
    scored = steered_score(gait, True, EELS, worlds, reference, 2.0, wide)
    assert scored.reason is None and len(scored.rows) == 1  # steered, envelope unchecked
    steered, _, _ = add_steering(gait, EELS, u_max=0.3)
    failing = [c.name for c in steering_checks(steered, EELS, 2.0) if not c.passed]
    assert failing  # certification's own replays refuse it
    refused = steered_score(gait, True, EELS, worlds, reference, 2.0, replace(wide, certified=True))
    assert refused.score == NOT_STEERABLE and refused.rows == ()
    assert all(name in (refused.reason or "") for name in failing)
    default = steered_score(gait, True, EELS, worlds, reference, 2.0, BlockOptions(certified=True))
    assert default.reason is None and len(default.rows) == 1  # steer's own block certifies


def test_a_candidate_that_would_not_certify_is_not_steered(
    repo: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("a candidate that fails its open-loop checks must not be steered")

    monkeypatch.setattr(module, "add_steering", never)
    gait = load_gait(repo / SEARCHED)
    scored = steered_score(gait, False, EELS, drawn_worlds(1, 0, (0, 0)), Reference(1.0, 1.0), 1.0)
    assert scored.score == NOT_CERTIFIABLE and scored.rows == () and scored.reason


def test_a_gait_that_steer_refuses_scores_above_one_that_would_not_certify(repo: Path) -> None:
    # The mirror image of the feed-forward K = 2 fit turns right at every u (docs/results.md).
    gait = mirror_image(load_gait(repo / "studio/zoo/gaits/eels-smooth-k2h-ff.json"), EELS)
    scored = steered_score(gait, True, EELS, drawn_worlds(1, 0, (0, 0)), Reference(1.0, 1.0), 1.0)
    assert scored.score == NOT_STEERABLE > NOT_CERTIFIABLE
    assert "same way" in (scored.reason or "")


def test_the_score_is_the_bar_on_the_steered_runs_of_its_worlds(repo: Path) -> None:
    gait = load_gait(repo / SEARCHED)
    worlds = drawn_worlds(2, 3, (-15.0, 15.0))
    reference = Reference(4.0, 4.0)  # 1 m/s from rest: a draw within it meets the distance half
    scored = steered_score(gait, True, EELS, worlds, reference, 4.0)
    steered, _, _ = add_steering(gait, EELS)  # the block `steer` gives it
    terms = []
    for world, (lateral, ratio) in zip(worlds, scored.rows, strict=True):
        imu = ImuErrors(seed=world.imu_seed)
        held = run_on_line(steered, EELS, True, world.line_offset, world.variant, 4.0, imu=imu)
        along, _ = line_coordinates(held.replay.chassis_origin, LINE_YAW_OFFSET + world.line_offset)
        assert lateral == held.lateral_max
        assert ratio == float(np.interp(4.0, held.replay.time, along)) / 4.0
        terms.append(
            -max(lateral - LATERAL_FREE, 0.0) - DISTANCE_WEIGHT * max(DISTANCE_FREE - ratio, 0.0)
        )
    kept = sum(lat <= BAR_LATERAL and r >= BAR_DISTANCE for lat, r in scored.rows)
    assert scored.kept == kept
    assert scored.score == pytest.approx(float(np.mean(terms)) + KEPT_BONUS * kept)
    assert len({round(lat, 6) for lat, _ in scored.rows}) == 2  # the worlds differ


def test_a_steered_search_scores_every_candidate_steered(repo: Path) -> None:
    settings = SearchSettings(
        budget=3,
        duration=3.0,
        popsize=2,
        steered_worlds=1,
        reference=Reference(3.0, 3.0),
    )
    result = search(load_gait(repo / SEARCHED), EELS, settings)
    assert result.start.steered is not None and result.best.steered is not None
    assert result.best.score == result.best.steered.score
    assert len(result.best.steered.rows) == 1
    assert result.certification.passed
    with pytest.raises(ConfigError, match="reference"):
        SearchSettings(steered_worlds=2)
    with pytest.raises(ConfigError):
        SearchSettings(steered_worlds=-1)


def test_the_reference_is_the_gaits_policy_found_by_its_hash(repo: Path) -> None:
    found = policy_reference(load_gait(repo / SEARCHED).provenance.policy_hash)
    assert found is not None and found.name == "eels-smooth"
    assert found.span == pytest.approx(30.0) and found.distance == pytest.approx(38.67, abs=0.01)
    assert policy_reference("sha256:" + "0" * 64) is None
    with pytest.raises(ConfigError):
        Reference(0.0, 30.0)


def test_the_search_command_needs_a_reference_to_score_steered(
    repo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "found.json"
    argv = ["search", str(repo / "gaits/seels-fourier-k4h.json"), "--robot", "seels"]
    assert main([*argv, "--steered-worlds", "2", "--out", str(out)]) == 2
    assert "--reference-distance" in capsys.readouterr().err
    assert main([*argv, "--steered-worlds", "2", "--reference-distance", "0", "--out", str(out)])
    assert not out.exists()


def test_the_search_command_gives_candidates_the_block_it_is_told(
    repo: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[SearchSettings] = []

    def capture(gait, robot, settings, progress):  # type: ignore[no-untyped-def]
        seen.append(settings)
        raise ConfigError("captured")  # nothing searched, nothing written

    monkeypatch.setattr(cli_gait, "search", capture)
    out = tmp_path / "found.json"
    argv = ["search", str(repo / "studio/zoo/gaits/seels-straight-k2h-cma.json"), "--robot"]
    steer = ["--steer-axis", "z", "--steer-u-max", "0.13", "--steer-taper", "1,0.5,-1"]
    steer += ["--steer-certified"]
    tail = ["--steered-worlds", "3", "--capsule-worlds", "2", "--reference-distance", "30"]
    assert main([*argv, "seels", *steer, *tail, "--out", str(out)]) == 2
    assert seen[0].block == BlockOptions("z", 0.13, (1.0, 0.5, -1.0), certified=True)
    assert seen[0].capsule_worlds == 2 and seen[0].steered_worlds == 3
    assert main([*argv, "seels", *tail, "--out", str(out)]) == 2
    assert seen[1].block == BlockOptions()  # steer's defaults
    assert main([*argv, "seels", *steer, "--out", str(out)]) == 2  # not steered: refused
    assert len(seen) == 2 and not out.exists()
