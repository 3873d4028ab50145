from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import pytest

from shared.errors import GaitFileError, SignatureError
from shared.gaitfile import parse_gait
from shared.gaitsig import parse_trusted_comment, sign_gait, trusted_comment_for, verify_gait
from shared.minisign import generate_key, sign, signature_path
from shared.robot import load_robot


@pytest.fixture
def gait_path(tmp_path: Path, example_gait_dict: dict[str, Any]) -> Path:
    path = tmp_path / "gait.json"
    path.write_text(json.dumps(example_gait_dict, indent=2))
    return path


def test_sign_then_verify(gait_path: Path) -> None:
    key = generate_key()
    sig = sign_gait(gait_path, key)
    assert sig == signature_path(gait_path)
    result = verify_gait(gait_path, key.public, load_robot("eels"))
    assert result.gait.gait_id == "eels-example-1"
    assert result.signature.key_id_hex == key.key_id_hex
    assert result.signature.trusted_comment == (
        "snakegait gait_id=eels-example-1 robot=eels schema_version=1"
    )


def test_order_signature_before_anything_else(gait_path: Path) -> None:
    key = generate_key()
    sign_gait(gait_path, key)
    gait_path.write_text(gait_path.read_text().replace('"ramp_in": 2.0', '"ramp_in": 0.0'))
    with pytest.raises(SignatureError, match="does not match the file"):
        verify_gait(gait_path, key.public, load_robot("eels"))
    signature_path(gait_path).unlink()
    with pytest.raises(SignatureError, match="cannot read"):
        verify_gait(gait_path, key.public, load_robot("eels"))


def test_signed_for_another_robot_is_refused(gait_path: Path) -> None:
    key = generate_key()
    sign_gait(gait_path, key)
    with pytest.raises(GaitFileError, match="gait is for 'eels', not 'seels'"):
        verify_gait(gait_path, key.public, load_robot("seels"))


def test_comment_that_disagrees_with_the_file_is_refused(gait_path: Path) -> None:
    key = generate_key()
    gait = parse_gait(gait_path.read_bytes())
    lying = trusted_comment_for(gait).replace("gait_id=eels-example-1", "gait_id=other")
    signature_path(gait_path).write_text(sign(gait_path.read_bytes(), key, lying))
    with pytest.raises(SignatureError, match="signed for gait_id=other"):
        verify_gait(gait_path, key.public, load_robot("eels"))


def test_foreign_comment_is_refused() -> None:
    with pytest.raises(SignatureError, match="not a snakegait"):
        parse_trusted_comment("timestamp:1700000000\tfile:gait.json")
    with pytest.raises(SignatureError, match="lacks robot"):
        parse_trusted_comment("snakegait gait_id=a schema_version=1")


def test_the_gait_is_read_once_and_what_is_parsed_is_what_was_verified(
    gait_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The file is swapped for another validly *formed* gait right after its first read: a
    # verifier that reads twice would parse the swapped one; ours verified and parsed the
    # bytes of the one read.
    key = generate_key()
    sign_gait(gait_path, key)
    signed_text = gait_path.read_text()
    swapped = signed_text.replace('"ramp_in": 2.0', '"ramp_in": 0.5')
    assert swapped != signed_text
    opens: list[str] = []
    real_open = Path.open

    def counting_open(self: Path, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        handle = real_open(self, mode, *args, **kwargs)
        if self != gait_path or "r" not in mode:
            return handle
        opens.append(mode)
        data = handle.read()
        handle.close()
        with real_open(gait_path, "w") as out:  # the swap, right after this read
            out.write(swapped)
        return io.BytesIO(data) if "b" in mode else io.StringIO(data)

    monkeypatch.setattr(Path, "open", counting_open)
    result = verify_gait(gait_path, key.public, load_robot("eels"))
    assert opens == ["rb"]  # one open of the gait file
    assert result.gait.ramp_in == 2.0  # the signed content, not the swapped one


def test_an_oversized_gait_is_refused_after_reading_one_byte_more(gait_path: Path) -> None:
    key = generate_key()
    sign_gait(gait_path, key)
    size = gait_path.stat().st_size
    with pytest.raises(GaitFileError, match=f"over {size - 1} bytes"):
        verify_gait(gait_path, key.public, load_robot("eels"), max_bytes=size - 1)
    assert verify_gait(gait_path, key.public, load_robot("eels"), max_bytes=size).gait
