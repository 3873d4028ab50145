"""The gait loader under fuzzing (a short run of benchmarks/fuzz_gait.py), and the cases that
fuzzing found, kept as regression tests: each is refused with exit 2 and one line."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import pytest

from onboard.cli import main
from shared.errors import GaitFileError
from shared.gaitfile import parse_gait
from shared.gaitsig import trusted_comment_for
from shared.minisign import generate_key, sign, write_key_pair

from ..conftest import load_script

pytest.importorskip("hypothesis")

REPO = Path(__file__).resolve().parents[2]
FOUND = Path(__file__).resolve().parent / "fuzz_found"


@pytest.mark.skipif(
    not (REPO / "benchmarks/fuzz_gait.py").exists(), reason="needs the source tree's benchmarks"
)
def test_a_short_fuzz_run_finds_no_crash_hang_or_forgery(tmp_path: Path) -> None:
    fuzz = load_script("fuzz_gait", "benchmarks/fuzz_gait.py")
    harness = fuzz.fuzz(400, seed=1, work=tmp_path)
    assert sum(harness.counts.values()) == 400
    assert fuzz.findings(harness) == 0, harness.found[:3]
    # Every family was refused somewhere (the fuzzer reached the checks), and nothing forged
    # got through: only trusted, intact signatures were accepted.
    for family in fuzz.FAMILIES:
        assert harness.counts[(family, "refused")] > 0, family


@pytest.mark.parametrize("case", sorted(FOUND.glob("*.json")), ids=lambda p: p.stem)
def test_found_cases_are_refused_with_exit_2_on_one_line(
    case: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Signed by a trusted key, so each goes past the signature to the check it once broke.
    key = generate_key()
    write_key_pair(key, tmp_path / "keys", "trusted")
    data = case.read_bytes()
    gait = tmp_path / "gait.json"
    gait.write_bytes(data)
    comment = "snakegait x"  # an unparsable case: any comment will do
    with contextlib.suppress(GaitFileError):
        comment = trusted_comment_for(parse_gait(data))
    (tmp_path / "gait.json.minisig").write_text(sign(data, key, comment))
    code = main(["verify", str(gait), "--keys", str(tmp_path / "keys"), "--robot", "eels"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("snakegait-onboard: "), err
    assert json.loads(data)  # the case itself is kept as the fuzzer wrote it
