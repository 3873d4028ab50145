"""CMA-ES direct search in the certified space (studio.gaits.search), on real replays."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from shared.gaiteval import GaitCoefficients, coefficients, gait_bounds, positions
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.cli.app import main
from studio.gaits import search as search_module
from studio.gaits.limits import scale_into_limits
from studio.gaits.mirror import mirror_image
from studio.gaits.pipeline import fourier_form
from studio.gaits.search import (
    FAILED,
    SearchSettings,
    candidate,
    gait_with,
    score_gait,
    score_gaits,
    search,
)
from studio.sim import planned
from studio.sim.replay import Replay, replay_gait, replay_population

ROBOT = load_robot("seels")


def _detuned(repo: Path):  # type: ignore[no-untyped-def]
    """The ready SEELS gait with its amplitudes shrunk and its offsets pushed aside."""
    base = load_gait(repo / "gaits" / "seels-fourier-k4h.json")
    c = coefficients(base)
    side = np.linspace(-0.1, 0.1, c.n_joints)
    worse = GaitCoefficients(c.offset + side, 0.6 * c.amplitude, c.frequency_hz, c.phase)
    return gait_with(base, worse, ROBOT, "seels-detuned", "detuned for a test")


def _detuned_file(repo: Path, directory: Path) -> Path:
    """:func:`_detuned` written to ``directory``, for the command."""
    start = directory / "start.json"
    start.write_text(_detuned(repo).model_dump_json())
    return start


def test_search_improves_a_detuned_gait_on_a_small_budget(repo: Path) -> None:
    start = _detuned(repo)
    settings = SearchSettings(budget=36, duration=6.0, popsize=6, sigma=1.0, scale_step=0.25)
    result = search(start, ROBOT, settings)
    assert result.evaluations <= settings.budget
    assert result.best.score > result.start.score + 0.1  # m along the line, net of the cost
    assert result.certification.passed and result.gait.certificate is not None
    assert result.gait.gait_id == "seels-detuned-cma"
    # What was certified is what was scored: the certificate's replay has the best's distance.
    assert result.gait.certificate.replay.distance == pytest.approx(result.best.distance)
    scores = [score for _, score in result.history]
    assert scores == sorted(scores)  # the best so far never gets worse


def test_a_failing_candidates_replay_stops_early_and_scores_the_same(
    repo: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A candidate whose replay already fails certification's tracking check stops there
    (one ``mujoco.rollout`` call of 50 cycles at a time here) and scores FAILED, as its whole
    replay does; a passing one runs in full.  The scores are those of whole replays."""
    base = load_gait(repo / "gaits" / "seels-fourier-k4h.json")
    c = coefficients(base)
    # 1.6 × the amplitudes: sustained tracking error past the limit late in a 3 s replay.
    loud = GaitCoefficients(c.offset, 1.6 * c.amplitude, c.frequency_hz, c.phase)
    gaits = [base, gait_with(base, loud, ROBOT, "seels-loud", "too loud for a test")]
    settings = SearchSettings(duration=3.0)
    monkeypatch.setattr(planned, "ROLLOUT_CHUNK", 50)
    seen: list[Replay] = []

    def recorded(*args: Any, **kwargs: Any) -> list[Replay]:
        replays = replay_population(*args, **kwargs)
        seen.extend(replays)
        return replays

    monkeypatch.setattr(search_module, "replay_population", recorded)
    early = score_gaits(gaits, ROBOT, settings)
    whole = [replay_gait(gait, ROBOT, duration=3.0) for gait in gaits]
    assert [r.gave_up for r in whole] == [None, None]
    assert seen[0].gave_up is None and len(seen[0].time) == len(whole[0].time)
    assert seen[1].gave_up is not None and "tracking" in seen[1].gave_up
    assert len(seen[1].time) < len(whole[1].time)
    assert early[0].certifiable and early[1].score == FAILED and not early[1].certifiable
    assert early[0] == search_module._score(whole[0], ROBOT, settings)
    assert early[1].score == search_module._score(whole[1], ROBOT, settings).score


def test_every_candidate_stays_inside_the_bounds() -> None:
    c = GaitCoefficients(
        np.zeros(ROBOT.n_joints),
        np.full((ROBOT.n_joints, 1), 0.5),
        np.full((ROBOT.n_joints, 1), 0.5),
        np.zeros((ROBOT.n_joints, 1)),
    )
    settings = SearchSettings()
    far = candidate(c, np.full(2 * ROBOT.n_joints, 40.0), settings)  # 2 rad aside, ×e⁴ amplitude
    assert np.all(gait_bounds(far).max_abs_velocity > ROBOT.velocity_limits())
    projected, _ = scale_into_limits(far, ROBOT)
    assert np.all(gait_bounds(projected).max_abs_velocity <= ROBOT.velocity_limits())
    with pytest.raises(ValueError, match="search point"):
        candidate(c, np.zeros(3), settings)


def test_phase_shifts_move_each_joint_in_time_keeping_its_waveform(repo: Path) -> None:
    c = coefficients(load_gait(repo / "gaits" / "seels-fourier-k4h.json"))
    n = c.n_joints
    settings = SearchSettings(phase_step=0.05)
    assert settings.dimensions(n) == 3 * n
    x = np.zeros(3 * n)
    x[2 * n :] = np.linspace(-20.0, 20.0, n)  # up to ±1 rad of the fundamental
    shifted = candidate(c, x, settings)
    lowest = c.frequency_hz[c.amplitude > 0].min()
    tau = 0.05 * x[2 * n :] / (2 * np.pi * lowest)
    t = np.linspace(0.0, 7.0, 301)
    moved = positions(shifted, t)
    for j in range(n):
        expected = positions(c, t + tau[j])[:, j]
        np.testing.assert_allclose(moved[:, j], expected, atol=1e-9)
    # Without phase_step the point has 2J numbers and phases stay.
    with pytest.raises(ValueError, match="search point"):
        candidate(c, x, SearchSettings())
    with pytest.raises(ValueError, match="phase_step"):
        SearchSettings(phase_step=-1.0)


def test_a_gait_of_another_robot_is_refused(repo: Path) -> None:
    eels = load_gait(repo / "gaits" / "eels-fourier-k4h.json")
    with pytest.raises(ValueError, match="not for seels"):
        search(eels, ROBOT, SearchSettings(budget=2, duration=1.0))
    with pytest.raises(ValueError, match="budget"):
        SearchSettings(budget=0)


def test_lateral_divergence_beyond_the_limit_costs_distance(repo: Path) -> None:
    start = _detuned(repo)
    free = score_gait(start, ROBOT, SearchSettings(duration=6.0, lateral_limit=10.0))
    assert free.certifiable and free.score == pytest.approx(free.distance)
    costly = score_gait(
        start, ROBOT, SearchSettings(duration=6.0, lateral_limit=0.0, lateral_weight=10.0)
    )
    assert costly.score == pytest.approx(free.distance - 10.0 * free.lateral)


def test_search_command_writes_a_certified_gait(
    repo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    start = _detuned_file(repo, tmp_path)
    out = tmp_path / "better.json"
    argv = ["search", str(start), "--robot", "seels", "--budget", "8", "--duration", "4"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "search: 8/8 replays" in printed.err and "wrote" in printed.out
    assert load_gait(out).certificate is not None
    assert main([*argv, "--out", str(out)]) == 2  # never overwrites


def test_search_mirror_starts_from_the_gaits_mirror_image(
    repo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    start = _detuned_file(repo, tmp_path)
    out = tmp_path / "second.json"
    argv = ["search", str(start), "--robot", "seels", "--budget", "2", "--duration", "4"]
    assert main([*argv, "--mirror", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    short = SearchSettings(duration=4.0)
    image = score_gait(mirror_image(_detuned(repo), ROBOT), ROBOT, short)
    own = score_gait(_detuned(repo), ROBOT, short)
    assert round(image.distance, 2) != round(own.distance, 2)  # the test can tell them apart
    assert f"start: {image.distance:.2f} m along the line" in printed
    found = load_gait(out)
    assert found.gait_id == "seels-detuned-mirror-cma" and found.certificate is not None


def test_with_frictions_a_candidate_scores_its_worst_replay(repo: Path) -> None:
    start = _detuned(repo)
    short = SearchSettings(duration=4.0, lateral_limit=10.0)
    each = [score_gait(start, ROBOT, replace(short, frictions=(mu,))) for mu in (0.6, 1.0, 1.4)]
    assert len({round(e.distance, 9) for e in each}) == 3  # friction changes the replay
    worst = score_gait(start, ROBOT, replace(short, frictions=(0.6, 1.0, 1.4)))
    assert worst.score == min(e.score for e in each)
    assert score_gait(start, ROBOT, replace(short, frictions=(1.0,))) == each[1]
    with pytest.raises(ValueError, match="frictions"):
        SearchSettings(frictions=(0.0,))


def test_a_phase_moved_past_a_turn_is_written_within_one() -> None:
    # benchmarks/gait_sensitivity.py crashed: a draw moved a phase to 6.91 rad, which the gait
    # schema refuses (phases are within one turn); the same sine is written as 6.91 − 2π.
    c = GaitCoefficients(
        np.zeros(ROBOT.n_joints),
        np.full((ROBOT.n_joints, 1), 0.3),
        np.full((ROBOT.n_joints, 1), 0.5),
        np.full((ROBOT.n_joints, 1), 6.911347152278166),
    )
    form = fourier_form(c, ROBOT.joint_names)
    phase = form.joints[0].components[0].phase
    assert 0.0 <= phase < 2 * np.pi
    assert phase == pytest.approx(6.911347152278166 - 2 * np.pi)


@pytest.mark.slow
def test_a_search_gives_the_same_result_wherever_its_replays_run(repo: Path) -> None:
    """In this process, on two worker processes, and on a local Ray: the same gait, scored the
    same, generation by generation."""
    start = _detuned(repo)
    settings = SearchSettings(budget=9, duration=1.0, popsize=4, sigma=1.0)
    here = search(start, ROBOT, settings)
    for where in (replace(settings, workers=2), replace(settings, address="local")):
        there = search(start, ROBOT, where)
        assert there.best == here.best and there.history == here.history
        assert there.gait.form == here.gait.form
