"""studio.gaits.retime and ``snakegait-studio retime``: the same rate bound, faster; on the rate
feed-forward K = 2 fit of zoo/eels-smooth it goes further in the real replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.gaiteval import coefficients, evaluate, gait_bounds
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.cli.app import main as studio_main
from studio.errors import StudioError
from studio.gaits.certify import certify
from studio.gaits.retime import SCALED, retimed

ROOT = Path(__file__).resolve().parents[3]
FIT = ROOT / "studio/zoo/gaits/eels-smooth-k2h-ff.json"
EELS = load_robot("eels")


@pytest.mark.parametrize("factor", [0.8, 1.25])
def test_every_sine_goes_k_times_faster_at_its_own_rate(factor: float) -> None:
    gait = load_gait(FIT)
    faster, scale = retimed(gait, EELS, factor)
    before, after = coefficients(gait), coefficients(faster)
    np.testing.assert_allclose(after.frequency_hz, before.frequency_hz * factor, rtol=1e-12)
    np.testing.assert_array_equal(after.offset, before.offset)
    free = scale >= SCALED  # joints the limits did not scale back
    assert free.any()
    np.testing.assert_allclose(
        after.amplitude[free], before.amplitude[free] / factor, rtol=1e-8, atol=1e-12
    )
    rate_before = gait_bounds(before).max_abs_velocity
    rate_after = gait_bounds(after).max_abs_velocity
    # The proved bound of a periodic gait is its sampled maximum plus a margin for the samples'
    # spacing, which moves with the frequency: equal to 0.2 % (measured 0.11 % at most).
    np.testing.assert_allclose(rate_after[free], rate_before[free], rtol=2e-3)
    assert np.all(rate_after <= rate_before * (1 + 2e-3))
    assert faster.command_law == gait.command_law == "rate_feedforward"
    assert faster.certificate is None and faster.steering is None
    assert faster.gait_id == f"{gait.gait_id}-x{factor:g}"
    assert f"×{factor:g}" in (faster.provenance.note or "")


def test_the_retimed_fit_certifies_and_goes_further() -> None:
    gait = load_gait(FIT)
    faster, _ = retimed(gait, EELS, 1.25)
    result = certify(faster, EELS)
    assert result.passed, result.reasons
    assert result.metrics is not None and gait.certificate is not None
    # measured: 45.37 m against 34.27 m in the same 30 s of gait
    assert result.metrics.distance > 1.2 * gait.certificate.replay.distance


@pytest.mark.parametrize("shift", [0.34, -1.7, 12.5])
def test_a_shift_starts_the_retimed_formula_later_in_its_own_time(shift: float) -> None:
    gait = load_gait(FIT)
    plain, _ = retimed(gait, EELS, 1.3)
    moved, _ = retimed(gait, EELS, 1.3, shift)
    a, b = coefficients(plain), coefficients(moved)
    t = np.linspace(0.0, 3.0, 301)
    np.testing.assert_allclose(evaluate(b, t)[0], evaluate(a, t + shift)[0], atol=1e-9)
    np.testing.assert_allclose(evaluate(b, t)[1], evaluate(a, t + shift)[1], atol=1e-8)
    assert np.all((b.phase >= 0) & (b.phase < 2 * np.pi))  # still angles within one turn
    np.testing.assert_array_equal(b.amplitude, a.amplitude)
    assert moved.gait_id == f"{gait.gait_id}-x1.3-s{shift:g}"
    assert f"started {shift:g} s on" in (moved.provenance.note or "")


def test_no_shift_is_the_plain_retime_to_the_bit() -> None:
    gait = load_gait(FIT)
    a, b = retimed(gait, EELS, 1.25)[0], retimed(gait, EELS, 1.25, 0.0)[0]
    assert a.model_dump() == b.model_dump()
    with pytest.raises(StudioError, match="shift"):
        retimed(gait, EELS, 1.25, float("inf"))


@pytest.mark.parametrize("factor", [0.1, 5.0, float("nan")])
def test_a_factor_out_of_range_is_refused(factor: float) -> None:
    with pytest.raises(StudioError, match="factor"):
        retimed(load_gait(FIT), EELS, factor)


def test_a_serpentoid_and_another_robots_gait_are_refused() -> None:
    with pytest.raises(StudioError, match="serpentoid"):
        retimed(load_gait(ROOT / "gaits/seels-serpentoid.json"), load_robot("seels"), 1.2)
    with pytest.raises(StudioError, match="not for seels"):
        retimed(load_gait(FIT), load_robot("seels"), 1.2)


def test_the_cli_scans_without_writing_and_writes_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gait = tmp_path / "g.json"
    gait.write_bytes(FIT.read_bytes())
    assert studio_main(["retime", str(gait), "--robot", "eels", "--scan", "1", "1.25"]) == 0
    table = capsys.readouterr().out
    assert table.count("| yes |") == 2 and sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]
    assert studio_main(["retime", str(gait), "--robot", "eels", "--factor", "1.25"]) == 0
    written = tmp_path / "g-x1.25.json"
    assert load_gait(written).certificate is not None
    before = written.read_bytes()
    assert studio_main(["retime", str(gait), "--robot", "eels", "--factor", "1.25"]) != 0
    assert "exists" in capsys.readouterr().err and written.read_bytes() == before
    shift = ["--factor", "1.25", "--shift", "0.2"]
    assert studio_main(["retime", str(gait), "--robot", "eels", *shift]) == 0
    assert load_gait(tmp_path / "g-x1.25-s0.2.json").gait_id.endswith("-x1.25-s0.2")
