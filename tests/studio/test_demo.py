"""The demo path end to end on a short horizon: the bus run agrees with the studio's replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from shared.robot import load_robot
from studio.cli.app import main
from studio.demo import ZOO, default_sources

ROOT = ZOO.parents[1]


@pytest.mark.slow
@pytest.mark.usefixtures("quiet_home")
def test_demo_runs_the_signed_gait_over_can(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # SEELS: its hand-made gait's 4 s bus run repeats its replay (1.013-1.016 over 6 runs with
    # the executor's old velocity feed-forward; its ready K = 4 gait 1.000 in lock-step without
    # it).  The EELS one's varied 0.84-1.19 with the feed-forward; without it, it is steady but
    # off: 1.211-1.225 over 5 runs and 1.216 in lock-step, a plant difference in its ramp-in not
    # yet found (docs/results.md).  The EELS demo is `make demo`'s, with the learned gait.
    out = tmp_path / "demo"
    argv = ["demo", "--robot", "seels", "--policy", "handmade", "--duration", "4"]
    code = main([*argv, "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary
    assert summary["final_state"] == "IDLE" and summary["faults"] == []
    for name in ("rollout.npz", "gait.json", "gait.json.minisig", "telemetry.jsonl"):
        assert (out / name).exists(), name
    assert (out / "onboard" / "can.log").exists() and (out / "onboard" / "events.jsonl").exists()
    assert sorted(p.name for p in (out / "trusted-keys").iterdir()) == ["demo.pub"]
    assert "DEMO KEY" in (out / "keys" / "README.txt").read_text()
    # The robot moved on the bus about as far as the replay said it would (measured 0.99 for
    # a 20 s run; a short run's ramps weigh more).
    assert summary["replay"]["distance"] > 1.0
    assert summary["distance_ratio"] == pytest.approx(1.0, abs=0.1)
    assert summary["frames_sent"] >= 20 * summary["cycles"]
    # The command line prints the summary's table last (studio.cli.demo), its numbers the file's.
    printed = capsys.readouterr().out
    table = printed[printed.index("snakegait demo: seels") :]
    assert f"bus / replay distance: {summary['distance_ratio']:.3f}" in table
    assert f"{summary['bus_run']['distance']:.2f}" in table and "wall time" in table
    # The demo folder as a rerun recording: logs placed in the world by the ground truth.
    assert main(["view", str(out), "--out", str(tmp_path / "demo.rrd")]) == 0
    chunks = list(RrdReader(tmp_path / "demo.rrd").stream().to_chunks())
    paths = {c.entity_path for c in chunks}
    assert {"/world/body", "/world/line", "/world/com_path", "/joints/bend/measured"} <= paths


def test_demo_refuses_a_used_output_folder(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "x").write_text("keep me")
    assert main(["demo", "--out", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "x").read_text() == "keep me"


def test_default_sources_try_the_paper_policies_then_the_residual_one() -> None:
    sources = default_sources(load_robot("eels"))
    assert sources[-1] == "handmade"
    committed = [Path(s) for s in sources[:-1]]
    names = ("eels-smooth", "eels", "eels-residual")
    assert [p.parent.name for p in committed] == [
        name for name in names if (ZOO / name / "policy.zip").exists()
    ]
    assert committed[0].parent.name == "eels-smooth"  # the paper's formulation first
    assert all(p.exists() for p in committed)


def test_demo_refuses_two_sources_before_writing_anything(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "demo"
    argv = ["demo", "--gait", str(ROOT / "gaits/seels-fourier-k4h.json"), "--policy", "handmade"]
    assert main([*argv, "--out", str(out)]) == 2
    assert "give one" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("robot", "gait", "why"),
    [
        ("eels", "gaits/seels-fourier-k4h.json", "a gait for seels, not eels"),
        ("seels", "studio/zoo/gaits/eels-serpentoid-tuned.json", "a gait for eels"),
    ],
)
def test_demo_refuses_a_gait_it_cannot_run(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys, robot: str, gait: str, why: str
) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--robot", robot, "--gait", str(ROOT / gait), "--out", str(out)]) == 2
    err = capsys.readouterr()
    assert why in err.out + err.err
    assert not (out / "gait.json").exists()  # nothing signed, nothing sent


def test_demo_refuses_an_uncertified_gait(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    data = json.loads((ROOT / "gaits/seels-fourier-k4h.json").read_text())
    data["certificate"] = None
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(data))
    out = tmp_path / "demo"
    assert main(["demo", "--robot", "seels", "--gait", str(bare), "--out", str(out)]) == 2
    err = capsys.readouterr()
    assert "not certified" in err.out + err.err
    assert not (out / "gait.json").exists()


@pytest.mark.slow
@pytest.mark.usefixtures("quiet_home")
def test_demo_runs_a_certified_gait_file_as_it_is(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    gait = ROOT / "gaits/seels-fourier-k4h.json"
    argv = ["demo", "--robot", "seels", "--gait", str(gait), "--duration", "3"]
    code = main([*argv, "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary
    assert summary["source"] == str(gait) and not (out / "rollout.npz").exists()
    ran = json.loads((out / "gait.json").read_text())
    assert ran["form"] == json.loads(gait.read_text())["form"]  # the formula, unchanged
    # Compared with the studio's replay over the bus run's span, not the certificate's 30 s.
    assert summary["replay"]["duration"] == pytest.approx(3.0 + ran["ramp_in"] + ran["ramp_out"])
    assert summary["distance_ratio"] == pytest.approx(1.0, abs=0.1)
