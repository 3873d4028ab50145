"""`snakegait-onboard verify`: every way a gait file can be wrong is refused with its own reason."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from onboard.cli import main
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, load_public_key, sign, signature_path, write_key_pair
from tests.certified import certify_by_hand


def run(capsys: pytest.CaptureFixture[str], gait: Path, keys: Path, robot: str = "eels"):  # type: ignore[no-untyped-def]
    code = main(["verify", str(gait), "--keys", str(keys), "--robot", robot])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_a_certified_signed_gait_passes(signed, example_gait_dict, capsys) -> None:  # type: ignore[no-untyped-def]
    write, keys = signed
    code, out, err = run(capsys, write(certify_by_hand(example_gait_dict)), keys)
    assert code == 0, err
    assert "gait eels-example-1: fourier, K = 2, robot eels" in out
    assert "twist_00" in out and "bend_09" in out


def _flip(path: Path, index: int) -> None:
    data = bytearray(path.read_bytes())
    data[index] ^= 0x01
    path.write_bytes(bytes(data))


def _flip_in_line(path: Path, line_no: int) -> None:
    lines = path.read_text().splitlines()
    if line_no in (1, 3):  # base64 lines: flip a decoded byte
        raw = bytearray(base64.b64decode(lines[line_no]))
        raw[20] ^= 0x01
        lines[line_no] = base64.b64encode(bytes(raw)).decode()
    else:
        lines[line_no] = lines[line_no][:-1] + chr(ord(lines[line_no][-1]) ^ 0x01)
    path.write_text("\n".join(lines) + "\n")


def test_bad_gait_files_each_refused_with_their_own_reason(  # type: ignore[no-untyped-def]
    signed, example_gait_dict, capsys, tmp_path
) -> None:
    write, keys = signed
    good = certify_by_hand(example_gait_dict)
    cases: dict[str, tuple[Path, str]] = {}

    cases["unsigned"] = (write(good, "unsigned.json", sign=False), "cannot read")
    stranger = generate_key()
    path = write(good, "stranger.json", sign=False)
    sign_gait(path, stranger)
    cases["unknown key"] = (path, "which is not trusted")
    path = write(good, "flipped-json.json")
    _flip(path, 40)
    cases["flipped JSON byte"] = (path, "signature does not match the file")
    path = write(good, "flipped-sig.json")
    _flip_in_line(signature_path(path), 1)
    cases["flipped signature byte"] = (path, "signature does not match the file")
    path = write(good, "flipped-comment.json")
    _flip_in_line(signature_path(path), 2)
    cases["flipped trusted comment"] = (path, "trusted comment was altered")
    other_robot = dict(good, robot=dict(good["robot"], name="seels"))
    cases["wrong robot"] = (write(other_robot, "seels.json"), "gait is for 'seels', not 'eels'")
    beyond = json.loads(json.dumps(example_gait_dict))
    beyond["form"]["joints"][0]["components"][0]["amplitude"] = 6.5
    beyond["form"]["joints"][0]["components"][0]["frequency_hz"] = 0.05
    cases["twist beyond its stop"] = (
        write(certify_by_hand(beyond), "windup.json"),
        "twist_00 may reach",
    )
    fast = json.loads(json.dumps(example_gait_dict))
    fast["form"]["joints"][3]["components"][0]["frequency_hz"] = 5.0
    cases["too fast"] = (write(certify_by_hand(fast), "fast.json"), "over its set-point rate")
    path = write(good, "nan.json", sign=False)
    path.write_text(path.read_text().replace('"offset": 0.0', '"offset": NaN', 1))
    sign_gait_raw(path)
    cases["NaN"] = (path, "finite")
    path = write(good, "truncated.json", sign=False)
    path.write_text(path.read_text()[:300])
    sign_gait_raw(path)
    cases["truncated"] = (path, "truncated.json")
    junk = tmp_path / "junk.json"
    junk.write_bytes(b"\x00junk" * (2 * 1024 * 1024))
    cases["10 MB of junk"] = (junk, "a gait file is at most")
    cases["not certified"] = (write(example_gait_dict, "uncertified.json"), "not certified")
    understated = certify_by_hand(example_gait_dict)
    understated["certificate"]["bounds"][5]["max_abs_velocity"] = 0.01
    cases["certificate understates"] = (
        write(understated, "understated.json"),
        "certificate.bounds.5.max_abs_velocity claims",
    )

    messages = {}
    for name, (path, expected) in cases.items():
        code, out, err = run(capsys, path, keys)
        assert code == 2, f"{name}: exit {code}"
        assert out == "", f"{name}: printed {out!r}"
        assert err.count("\n") == 1, f"{name}: {err!r}"
        assert expected in err, f"{name}: {err!r}"
        messages[name] = err
    assert len(set(messages.values())) == len(messages)  # each its own message


_RAW_KEY = generate_key()


def sign_gait_raw(path: Path) -> None:
    """Validly sign bytes that do not parse, so that the schema check is what refuses them
    (``shared.gaitsig.sign_gait`` would refuse to sign them)."""
    comment = "snakegait gait_id=x robot=eels schema_version=1"
    signature_path(path).write_text(sign(path.read_bytes(), _RAW_KEY, comment))


@pytest.fixture(autouse=True)
def _trust_raw_key(signed) -> None:  # type: ignore[no-untyped-def]
    _, keys = signed
    (keys / "raw.pub").write_text(_RAW_KEY.public.to_text())


def test_wrong_amplitude_for_seels_is_refused_too(gait_dict_for, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    data = certify_by_hand(gait_dict_for("seels"))
    data["form"]["joints"][2]["offset"] = 1.2  # 1.2 + 0.45 > 1.4 rad
    key = generate_key()
    write_key_pair(key, tmp_path / "k", "s")
    path = tmp_path / "g.json"
    path.write_text(json.dumps(certify_by_hand(data)))
    sign_gait(path, key)
    code, _, err = run(capsys, path, tmp_path / "k", robot="seels")
    assert code == 2
    assert "pitch_01 may reach" in err
    assert "position envelope" in err


def test_keys_an_attacker_could_touch_or_a_revoked_key_are_refused_with_exit_2(  # type: ignore[no-untyped-def]
    signed, example_gait_dict, capsys
) -> None:
    write, keys = signed
    gait = write(certify_by_hand(example_gait_dict))
    keys.chmod(0o777)
    code, _, err = run(capsys, gait, keys)
    assert code == 2 and "writable by others" in err and err.count("\n") == 1
    keys.chmod(0o755)
    signer = load_public_key(keys / "studio.pub")
    (keys / "revoked").write_text(f"{signer.key_id_hex}\n")
    other = generate_key()
    write_key_pair(other, keys, "other")
    (keys / "other.key").unlink()
    code, _, err = run(capsys, gait, keys)
    assert code == 2 and f"{signer.key_id_hex}, which is revoked" in err
