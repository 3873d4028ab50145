"""``snakegait-studio report``: the whole comparison on a reduced configuration, for real."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.artefacts import ZOO_GAITS, package_path
from studio.cli.app import main
from studio.errors import ConfigError
from studio.sim.replay import SteeringRun, line_coordinates, replay_gait
from studio.task.rollout import file_hash
from studio.view.report import CASES_FILE, QUICK, ReportSettings, figure_files, load_cases

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_the_quick_report_runs_end_to_end_and_every_figure_is_a_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "report"
    assert main(["report", "--quick", "--out", str(out)]) == 0
    text = (out / "REPORT.md").read_text()
    figures = figure_files(out)
    # Per robot: the K ablation, the joints and the paths; ACF's on EELS; the training curves.
    names = {f.name for f in figures}
    for robot in ("eels", "seels"):
        assert {f"{robot}-k-ablation.png", f"{robot}-joints.png", f"{robot}-paths.png"} <= names
    assert {"eels-acf.png", "training-curves.png"} <= names
    for figure in figures:
        assert figure.read_bytes()[:8] == PNG
        height, width, _ = matplotlib.image.imread(figure).shape
        assert height > 100 and width > 100
    # One row per gait in each robot's table, each with a certification verdict.
    for case in QUICK.cases:
        section = text.split(f"## {case.robot}\n", 1)[1]
        for label in ["RL policy", "RL + FFT", "RL + harmonic", "RL + LSR"] + [
            label for label, _ in case.gaits
        ]:
            assert f"| {label}" in section, label
    assert "| ACF (6 keyframes) |" in text.split("## seels\n")[0]
    # Every artefact's hash is the file's, and the robustness tables name every variant.
    for path, digest in re.findall(r"\| `([^`]+)` \| `(sha256:[0-9a-f]{64})` \|", text):
        assert file_hash(package_path(path)) == digest
    for variant in QUICK.variants:
        assert variant.name in text
    assert "## What each method cost" in text and "`eels-smooth`" in text
    assert "wrote" in capsys.readouterr().out
    _rows_agree_with_their_own_replays(text)


def _rows_agree_with_their_own_replays(text: str) -> None:
    """Each committed gait's row: its distance and largest lateral over the section's span, as a
    replay of the gait made here without the report (steered as certification steers it)."""
    for case in QUICK.cases:
        section = text.split(f"## {case.robot}\n", 1)[1].split("\n## ", 1)[0]
        span = float(re.search(r"Span: ([0-9.]+) s from rest", section).group(1))  # type: ignore[union-attr]
        robot = load_robot(case.robot)
        for label, path in case.gaits:
            cells = [
                c.strip() for c in section.split(f"| {label} |", 1)[1].split("\n")[0].split("|")
            ]
            distance, lateral_max = float(cells[0]), float(cells[3].split("/")[0])
            gait = load_gait(path)
            steering = SteeringRun() if gait.steering is not None else None
            replay = replay_gait(gait, robot, duration=span, steering=steering)
            within = replay.time <= span + 1e-9
            along, across = line_coordinates(replay.chassis_origin[within])
            assert abs(float(along[-1]) - distance) <= 0.005 + 1e-9, (label, along[-1], distance)
            assert abs(float(np.abs(across).max()) - lateral_max) <= 0.005 + 1e-9, label


def test_an_existing_report_is_not_overwritten(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "REPORT.md").write_text("keep me\n")
    assert main(["report", "--quick", "--out", str(tmp_path)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (tmp_path / "REPORT.md").read_text() == "keep me\n"


def test_settings_are_checked_and_figure_names_are_read_back(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="workers"):
        ReportSettings(workers=0)
    with pytest.raises(ValueError, match="no robots"):
        ReportSettings(cases=())
    (tmp_path / "REPORT.md").write_text("![a](a.png)\ntext [link](docs.md)\n![b](b.png)\n")
    assert figure_files(tmp_path) == [tmp_path / "a.png", tmp_path / "b.png"]


def test_the_cases_are_package_data_and_a_bad_cases_file_is_refused(tmp_path: Path) -> None:
    cases = load_cases(CASES_FILE)
    assert [c.robot for c in cases] == ["eels", "seels"]
    for case in cases:
        assert case.gaits and all(path.parent == ZOO_GAITS for _, path in case.gaits)
        for _, path in case.gaits:
            assert load_gait(path).robot.name == case.robot
    assert cases[0].acf_cycles == (1, 3) and cases[1].acf_cycles == (1,)  # the default
    own = tmp_path / "cases.toml"
    own.write_text(
        '[[robots]]\nrobot = "seels"\npolicy = "seels"\n'
        f'gaits = [["mine", "{ZOO_GAITS / "seels-serpentoid-tuned.json"}"]]\nacf_cycles = []\n'
    )
    (mine,) = load_cases(own)
    assert mine.gaits == (("mine", ZOO_GAITS / "seels-serpentoid-tuned.json"),)
    assert mine.acf_cycles == ()
    for text, message in (
        ('[[robots]]\nrobot = "eels"\npolicy = "eels"\ngait = []\n', "not gait"),
        ('[[robots]]\nrobot = "eels"\npolicy = "no-such-run"\n', "no policy zoo/no-such-run"),
        ('[[robots]]\nrobot = "eels"\npolicy = "eels"\ngaits = [["x", "nope.json"]]\n', "nope"),
        ("[robots\n", "not a report cases file"),
        ("", "no \\[\\[robots\\]\\]"),
    ):
        own.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_cases(own)


def test_the_report_reads_its_hand_made_gaits_from_the_zoo_as_the_robot_has_them() -> None:
    """The zoo's copies (package data, so an installed report runs) are the signed gaits/ ones."""
    root = Path(__file__).resolve().parents[4] / "gaits"
    for name in ("eels-fourier-k4h.json", "seels-fourier-k4h.json"):
        assert (ZOO_GAITS / name).read_bytes() == (root / name).read_bytes(), name
