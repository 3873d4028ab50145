"""studio.gaits.certify and the fit → certify → sign commands: what is refused, and what
verifies."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.cli import main as onboard_main
from onboard.schedule import RampWindows, ramp_in_target
from shared.errors import GaitFileError
from shared.gaiteval import GaitCoefficients, coefficients, evaluate
from shared.gaitfile import GaitFile, load_gait, parse_gait
from shared.robot import RobotDescription, load_robot
from studio.cli.app import main as studio_main
from studio.gaits.certify import (
    CertificationError,
    certify,
    replay_prefix_failure,
    retarget,
    stop_instants,
    sustained_tracking_error,
)
from studio.gaits.limits import ramps
from studio.gaits.pipeline import (
    BACKOFF_FLOOR,
    distil,
    lengthen_ramp_out,
    refused_on_stops_only,
    refused_on_tracking_only,
)
from studio.task.handmade import serpentoid_sidewinding_gait
from studio.task.rollout import load_rollout

ROOT = Path(__file__).resolve().parents[3]

REPO = Path(__file__).resolve().parents[3]


def _fourier(data: dict[str, Any], **changes: float) -> GaitFile:
    """The example gait with joint 0's first component changed."""
    data = json.loads(json.dumps(data))
    data["form"]["joints"][0]["components"][0].update(changes)
    return parse_gait(json.dumps(data))


def test_refuses_a_twist_bound_past_the_stop(example_gait_dict: dict[str, Any]) -> None:
    robot = load_robot("eels")  # joint 0 is a twist: stop at 2π, certified up to 2π − 0.25
    result = certify(_fourier(example_gait_dict, amplitude=6.2, frequency_hz=0.05), robot)
    assert not result.passed
    assert result.replay is None  # refused before anything moved
    assert any(r.startswith("position:twist_00") and "windup" in r for r in result.reasons)


def test_refuses_a_velocity_bound_over_the_rate_limit(example_gait_dict: dict[str, Any]) -> None:
    robot = load_robot("eels")  # 5 rad/s: 0.5 rad at 2 Hz reaches 2π rad/s
    result = certify(_fourier(example_gait_dict, amplitude=0.5, frequency_hz=2.0), robot)
    assert not result.passed
    assert [r.split(":")[1] for r in result.reasons if r.startswith("velocity")] == ["twist_00"]


def test_nan_never_reaches_certification(example_gait_dict: dict[str, Any]) -> None:
    text = json.dumps(example_gait_dict).replace('"amplitude": 0.3,', '"amplitude": NaN,', 1)
    assert "NaN" in text
    with pytest.raises(Exception, match="amplitude"):
        parse_gait(text)


def test_hand_made_serpentoid_certifies_with_replay_metrics() -> None:
    robot = load_robot("seels")
    result = certify(serpentoid_sidewinding_gait(robot), robot, replay_duration=6.0)
    assert result.passed, result.reasons
    certificate = result.gait.certificate
    assert certificate is not None
    assert certificate.replay.guard_clamps == 0
    assert certificate.replay.distance > 1.0  # it sidewinds along the line
    assert 0 < certificate.replay.max_tracking_error < 0.5
    assert {c.name.split(":")[0] for c in certificate.checks} >= {
        "position",
        "velocity",
        "acceleration",
        "sampled",
        "replay",
    }


def test_sustained_tracking_error_is_the_executor_guards_view() -> None:
    error = np.zeros((30, 2))
    error[5:14, 0] = 0.9  # 9 cycles: a transient for a 10-cycle guard
    error[15:25, 1] = 0.3  # 10 cycles
    assert sustained_tracking_error(error, 10) == pytest.approx(0.3)


def test_a_replay_prefix_fails_what_more_rows_cannot_mend() -> None:
    """``replay_prefix_failure`` (a search's early stop): a reason once the rows so far hold a
    sustained tracking error past certification's limit, or a twist past its bound; None
    before, whatever the rows after (a transient shorter than the guard's cycles is none)."""
    robot = load_robot("eels")
    joints, cycles = robot.n_joints, robot.safety.tracking_error_cycles
    limit = 0.8 * robot.safety.tracking_error_limit  # TRACKING_SHARE of the guard's limit
    error, position = np.zeros((40, joints)), np.zeros((40, joints))
    error[5 : 5 + cycles - 1, 3] = 2.0 * limit  # one cycle short of the guard's run
    assert replay_prefix_failure(robot, error, position) is None
    error[20 : 20 + cycles, 3] = 1.01 * limit
    assert replay_prefix_failure(robot, error[: 20 + cycles - 1], position[:29]) is None
    reason = replay_prefix_failure(robot, error[: 20 + cycles], position[: 20 + cycles])
    assert reason is not None and "tracking" in reason
    twist = int(np.flatnonzero(robot.twist_mask())[0])
    position[-1, twist] = -(robot.twist_bound() + 0.01)
    reason = replay_prefix_failure(robot, np.zeros((40, joints)), position)
    assert reason is not None and "twist" in reason


@pytest.fixture(scope="module")
def seels_rollout(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rollout") / "seels.npz"
    code = studio_main(
        ["rollout", "handmade", "--robot", "seels", "--steps", "240", "--out", str(path)]
    )
    assert code == 0
    return path


@pytest.mark.minisign
def test_distill_output_verifies_onboard_and_with_stock_minisign(
    seels_rollout: Path, tmp_path: Path
) -> None:
    keys = tmp_path / "keys"
    assert studio_main(["keygen", "--out", str(keys)]) == 0
    gait_path = tmp_path / "gait.json"
    args = ["distill", str(seels_rollout), "--robot", "seels", "--form", "fourier", "-k", "3"]
    args += ["--harmonic", "--duration", "8", "--key", str(keys / "studio.key")]
    assert studio_main([*args, "--out", str(gait_path)]) == 0
    gait = load_gait(gait_path)
    assert gait.certificate is not None and gait.n_components == 3
    assert gait.provenance.rollout_hash is not None
    trusted = tmp_path / "trusted"
    trusted.mkdir()
    shutil.copy(keys / "studio.pub", trusted)
    assert onboard_main(["verify", str(gait_path), "--keys", str(trusted), "--robot", "seels"]) == 0
    binary = shutil.which("minisign")
    assert binary is not None
    stock = subprocess.run(
        [binary, "-V", "-m", str(gait_path), "-p", str(keys / "studio.pub")],
        capture_output=True,
        text=True,
        check=False,
        stdin=subprocess.DEVNULL,
    )
    assert stock.returncode == 0, stock.stderr


def test_fit_then_certify_then_sign(seels_rollout: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    gait_path = tmp_path / "g.json"
    args = ["fit", str(seels_rollout), "--form", "serpentoid", "--duration", "6"]
    assert studio_main([*args, "--out", str(gait_path)]) == 0
    assert load_gait(gait_path).certificate is None
    keys = tmp_path / "keys"
    studio_main(["keygen", "--out", str(keys)])
    # Signing an uncertified gait is refused, and nothing is written.
    assert studio_main(["sign", str(gait_path), "--key", str(keys / "studio.key")]) == 2
    assert not gait_path.with_suffix(".json.minisig").exists()
    assert studio_main(["certify", str(gait_path), "--robot", "seels"]) == 0
    assert load_gait(gait_path).certificate is not None
    assert studio_main(["sign", str(gait_path), "--key", str(keys / "studio.key")]) == 0
    assert gait_path.with_suffix(".json.minisig").exists()
    assert "certified" in capsys.readouterr().out


def test_refused_certification_leaves_the_file_untouched(
    tmp_path: Path, example_gait_dict: dict[str, Any]
) -> None:
    gait_path = tmp_path / "g.json"
    bad = _fourier(example_gait_dict, amplitude=0.5, frequency_hz=2.0)
    gait_path.write_text(bad.model_dump_json())
    before = gait_path.read_bytes()
    assert studio_main(["certify", str(gait_path), "--robot", "eels"]) == 2
    assert gait_path.read_bytes() == before


@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "gaits").glob("*.json")))
def test_committed_gaits_still_verify(name: str) -> None:
    """The ready gaits must survive every contract change: schema, signature, bounds."""
    gait = load_gait(REPO / "gaits" / name)
    code = onboard_main(
        [
            "verify",
            str(REPO / "gaits" / name),
            "--keys",
            str(REPO / "gaits" / "keys"),
            "--robot",
            gait.robot.name,
        ]
    )
    assert code == 0


def test_some_gaits_are_committed() -> None:
    assert len(list((REPO / "gaits").glob("*.json"))) >= 2
    assert [p.name for p in (REPO / "gaits" / "keys").iterdir()] == ["snakegait-gaits.pub"]


def test_retarget_readdresses_a_gait_of_an_earlier_description_and_drops_its_certificate() -> None:
    robot = load_robot("seels")
    gait = load_gait(REPO / "gaits" / "seels-serpentoid.json")
    older = gait.model_copy(
        update={"robot": gait.robot.model_copy(update={"description_hash": "sha256:" + "1" * 64})}
    )
    with pytest.raises(GaitFileError, match="description"):
        certify(older, robot)
    moved = retarget(older, robot)
    assert moved.robot == gait.robot and moved.certificate is None
    assert moved.form == gait.form and moved.gait_id == gait.gait_id
    with pytest.raises(GaitFileError, match=r"robot\.name"):
        retarget(older, load_robot("eels"))


def test_a_run_stopped_anywhere_must_track_its_ramp_out() -> None:
    """Certification stops the run at the first cycle of RUNNING and at the middles of six
    parts of the span, and runs the replay checks on each.  The searched SEELS formula with the
    1.3 s ramp-out it was made with tracks the certificate's own replay (its ramp-out at the
    span's end) but not several stops, and is refused on them alone; with the 2.6 s it carries
    since, every stop tracks; the pipeline's answer to such a refusal finds that."""
    robot = load_robot("seels")
    committed = load_gait(REPO / "studio/zoo/gaits/seels-straight-k2h-cma.json")
    assert committed.ramp_out == pytest.approx(2.6)
    span = committed.certified_span
    assert span is not None
    stops = stop_instants(span, 1.0 / robot.control.command_rate_hz)
    assert stops[0] == pytest.approx(0.01) and len(stops) == 7 and max(stops) < span
    short = committed.model_copy(update={"ramp_out": 1.3, "certificate": None})
    refused = certify(short, robot, replay_duration=span)
    failed = [c.name for c in refused.checks if not c.passed]
    assert failed and all(n.startswith("stop at ") for n in failed), failed
    assert all(n.endswith(":replay:tracking_error") for n in failed), failed
    assert refused_on_stops_only(refused) and refused_on_tracking_only(refused)
    names = {c.name for c in refused.checks}
    assert {f"stop at {t:.2f} s:replay:tracking_error" for t in stops} <= names
    longer = lengthen_ramp_out(refused, robot, span)
    assert longer.passed and longer.gait.ramp_out == pytest.approx(2.6)
    assert "ramp-out 1.3 → 2.6 s" in longer.gait.provenance.note
    assert lengthen_ramp_out(longer, robot, span) is longer  # nothing to do


def _weaker_seels(tmp_path: Path, kp: float) -> RobotDescription:
    """SEELS with a softer position gain: the same gait, harder to track."""
    text = (ROOT / "shared/robots/seels.toml").read_text()
    path = tmp_path / "seels-soft.toml"
    path.write_text(re.sub(r"^kp = [0-9.]+", f"kp = {kp!r}", text, flags=re.M))
    return load_robot(path)


def test_a_fit_refused_on_tracking_alone_is_backed_off_until_it_certifies(
    seels_rollout: Path, tmp_path: Path
) -> None:
    robot = _weaker_seels(tmp_path, 300.0)
    rollout = load_rollout(seels_rollout)
    refused = distil(rollout, robot, k=3, duration=8.0, tracking_backoff=False)
    assert not refused.certification.passed
    assert refused_on_tracking_only(refused.certification)
    kept = distil(rollout, robot, k=3, duration=8.0)
    assert kept.certification.passed
    scale = kept.summary.scale
    # One scale for every joint, the largest of the bisection that certifies (measured 0.656).
    assert np.allclose(scale, scale[0]) and BACKOFF_FLOOR <= scale[0] < 1.0
    wider = distil(rollout, robot, k=3, duration=8.0, tracking_backoff=False)
    assert wider.summary.scale.max() == 1.0  # backing off is distil's, not the fit's
    c, c_refused = coefficients(kept.gait), coefficients(refused.gait)
    assert np.allclose(c.amplitude, c_refused.amplitude * scale[0])
    assert np.allclose(c.offset, c_refused.offset)
    assert "amplitudes scaled" in kept.gait.provenance.note


def test_no_back_off_below_the_floor(seels_rollout: Path, tmp_path: Path) -> None:
    robot = _weaker_seels(tmp_path, 150.0)  # not even half the amplitude tracks
    result = distil(load_rollout(seels_rollout), robot, k=3, duration=8.0)
    assert not result.certification.passed
    assert result.summary.scale.max() == 1.0  # the first refusal, as it was


@pytest.mark.parametrize("seed", range(20))
def test_the_ramp_in_keeps_the_rate_limit_while_the_gait_runs_on(seed: int) -> None:
    # The ramp-in blends onto a gait that runs on meanwhile, so its length is set by the gait's
    # whole reach, not by φ(0): with |φ(0)| it was 1.1-1.7 s for 5 of these 20 EELS gaits and
    # their set-points crossed the rate limit by 16-23 % (the guard would clamp them).
    robot = load_robot("eels")
    n, twist, limit = robot.n_joints, robot.twist_mask(), robot.velocity_limits()
    rng = np.random.default_rng(seed)
    offset = np.where(twist, rng.uniform(-2.0, 2.0, n), rng.uniform(-0.6, 0.6, n))
    amplitude = np.where(twist, 1.0, 0.6)[:, None] * rng.uniform(0.5, 1.0, (n, 1))
    c = GaitCoefficients(offset, amplitude, np.full((n, 1), 0.5), rng.uniform(0, 2 * np.pi, (n, 1)))
    ramp_in, _ = ramps(c, robot)
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    dt = 0.01  # the executor's 100 Hz
    previous = np.zeros(n)
    for k in range(1, round(ramp_in / dt) + 1):
        phi, phi_dot = evaluate(c, k * dt)
        setpoint, _ = ramp_in_target(phi, phi_dot, np.zeros(n), k * dt, ramp_in, windows)
        assert np.all(np.abs(setpoint - previous) / dt <= limit), (k * dt, ramp_in)
        previous = setpoint


def test_a_certificate_covers_the_whole_run_the_file_permits() -> None:
    # Before: seels-straight-k2h-cma.json said 30 s but its certificate's replay covered 17 s.
    robot = load_robot("seels")
    gait = load_gait(REPO / "gaits" / "seels-serpentoid.json")
    assert gait.duration == 30.0
    with pytest.raises(CertificationError, match="certified over all of them, not 17 s"):
        certify(gait, robot, replay_duration=17.0)
    result = certify(gait, robot)
    assert result.passed, result.reasons
    assert result.gait.certified_span is not None
    assert result.gait.certified_span >= 30.0 - 1e-9
    periodic = serpentoid_sidewinding_gait(robot)
    assert periodic.duration == "periodic"
    short = certify(periodic, robot, replay_duration=3.0)
    assert short.gait.certified_span == pytest.approx(3.0, abs=0.011)  # within a cycle


@pytest.mark.parametrize(
    "path",
    sorted([*(REPO / "gaits").glob("*.json"), *(REPO / "studio/zoo/gaits").glob("*-*.json")]),
)
def test_every_ready_gait_is_certified_over_its_whole_run(path: Path) -> None:
    if path.name == "costs.json":
        pytest.skip("not a gait")
    gait = load_gait(path)
    assert gait.certified_span is not None
    if isinstance(gait.duration, float):
        assert gait.certified_span >= gait.duration - 1e-6
