"""Minisign format: our signer and verifier against Debian's real ``minisign`` binary."""

from __future__ import annotations

import base64
import os
import shutil
import stat
import subprocess
from pathlib import Path

import pytest

from shared.errors import SignatureError
from shared.minisign import (
    PublicKey,
    SecretKey,
    generate_key,
    load_public_key,
    load_revoked,
    load_secret_key,
    load_trusted_keys,
    sign,
    sign_file,
    signature_path,
    verify,
    verify_file,
    write_key_pair,
)

DATA = b'{"gait_id": "demo", "robot": "eels"}\n' + bytes(range(40))


@pytest.fixture(scope="module")
def minisign_bin() -> str:
    path = shutil.which("minisign")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("CI must have Debian's minisign: apt-get install minisign")
        pytest.skip("Debian's minisign binary is not installed: apt-get install minisign")
    return path


def _minisign_verifies(binary: str, data_path: Path, pub: Path, sig: Path) -> bool:
    result = subprocess.run(
        [binary, "-V", "-m", str(data_path), "-p", str(pub), "-x", str(sig)],
        capture_output=True,
        text=True,
        check=False,
        stdin=subprocess.DEVNULL,
    )
    return result.returncode == 0


@pytest.fixture
def our_key(tmp_path: Path) -> tuple[SecretKey, Path, Path]:
    secret_path, public_path = write_key_pair(generate_key(), tmp_path / "keys", "studio")
    return load_secret_key(secret_path), secret_path, public_path


def test_key_files(our_key: tuple[SecretKey, Path, Path]) -> None:
    key, secret_path, public_path = our_key
    assert stat.S_IMODE(secret_path.stat().st_mode) == 0o600
    assert load_public_key(public_path) == key.public
    assert public_path.read_text().startswith(
        f"untrusted comment: minisign public key {key.key_id_hex}\n"
    )
    with pytest.raises(SignatureError, match="refusing to overwrite"):
        write_key_pair(generate_key(), secret_path.parent, "studio")


@pytest.mark.minisign
def test_minisign_accepts_what_we_sign(
    minisign_bin: str, our_key: tuple[SecretKey, Path, Path], tmp_path: Path
) -> None:
    key, _, public_path = our_key
    data_path = tmp_path / "gait.json"
    data_path.write_bytes(DATA)
    comment = "gait_id=demo robot=eels schema_version=1"
    sig_path = sign_file(data_path, key, comment)
    assert sig_path == signature_path(data_path) == tmp_path / "gait.json.minisig"
    result = subprocess.run(
        [minisign_bin, "-V", "-m", str(data_path), "-p", str(public_path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert f"Trusted comment: {comment}" in result.stdout


@pytest.mark.minisign
def test_we_accept_what_minisign_signs(minisign_bin: str, tmp_path: Path) -> None:
    secret_path, public_path = tmp_path / "m.key", tmp_path / "m.pub"
    subprocess.run(
        [minisign_bin, "-G", "-W", "-p", str(public_path), "-s", str(secret_path)],
        check=True,
        capture_output=True,
        stdin=subprocess.DEVNULL,
    )
    data_path = tmp_path / "gait.json"
    data_path.write_bytes(DATA)
    subprocess.run(
        [
            minisign_bin,
            "-S",
            "-s",
            str(secret_path),
            "-m",
            str(data_path),
            "-t",
            "made by minisign",
        ],
        check=True,
        capture_output=True,
        stdin=subprocess.DEVNULL,
    )
    public = load_public_key(public_path)
    verified = verify_file(data_path, load_trusted_keys(tmp_path))
    assert verified.trusted_comment == "made by minisign"
    assert verified.key_id_hex == public.key_id_hex
    # minisign's own unencrypted secret key signs here too, and minisign accepts the result.
    ours = sign(DATA, load_secret_key(secret_path), "re-signed by snakegait")
    (tmp_path / "gait.json.minisig").write_text(ours)
    assert _minisign_verifies(minisign_bin, data_path, public_path, signature_path(data_path))


@pytest.mark.minisign
def test_minisign_signs_with_our_secret_key(
    minisign_bin: str, our_key: tuple[SecretKey, Path, Path], tmp_path: Path
) -> None:
    key, secret_path, _ = our_key
    data_path = tmp_path / "f.bin"
    data_path.write_bytes(DATA)
    subprocess.run(
        [minisign_bin, "-S", "-s", str(secret_path), "-m", str(data_path), "-t", "ours"],
        check=True,
        capture_output=True,
        stdin=subprocess.DEVNULL,
    )
    assert verify_file(data_path, key.public).trusted_comment == "ours"


@pytest.mark.minisign
def test_legacy_signatures_are_refused(
    minisign_bin: str, our_key: tuple[SecretKey, Path, Path], tmp_path: Path
) -> None:
    key, secret_path, _ = our_key
    data_path = tmp_path / "f.bin"
    data_path.write_bytes(DATA)
    subprocess.run(
        [minisign_bin, "-S", "-l", "-s", str(secret_path), "-m", str(data_path)],
        check=True,
        capture_output=True,
        stdin=subprocess.DEVNULL,
    )
    with pytest.raises(SignatureError, match="legacy"):
        verify_file(data_path, key.public)


def _flip_decoded(line: str, index: int) -> str:
    raw = bytearray(base64.b64decode(line))
    raw[index] ^= 0x01
    return base64.b64encode(bytes(raw)).decode("ascii")


def _tampered_signatures(signature: str) -> list[tuple[str, str, bytes]]:
    """Every byte of the signed content flipped, one at a time (the untrusted comment is
    untrusted by design, so it is left alone)."""
    untrusted, sig_line, trusted, global_line = signature.splitlines()
    variants = []
    for index in range(len(base64.b64decode(sig_line))):
        tampered = _flip_decoded(sig_line, index)
        text = f"{untrusted}\n{tampered}\n{trusted}\n{global_line}\n"
        variants.append((f"signature byte {index}", text, DATA))
    prefix = "trusted comment: "
    for index in range(len(prefix), len(trusted)):
        char = chr(ord(trusted[index]) ^ 0x01)
        tampered = trusted[:index] + char + trusted[index + 1 :]
        text = f"{untrusted}\n{sig_line}\n{tampered}\n{global_line}\n"
        variants.append((f"trusted comment char {index}", text, DATA))
    for index in range(len(base64.b64decode(global_line))):
        tampered = _flip_decoded(global_line, index)
        text = f"{untrusted}\n{sig_line}\n{trusted}\n{tampered}\n"
        variants.append((f"global signature byte {index}", text, DATA))
    return variants


@pytest.mark.minisign
def test_flipped_bytes_anywhere_are_refused_by_both(
    minisign_bin: str, our_key: tuple[SecretKey, Path, Path], tmp_path: Path
) -> None:
    key, _, public_path = our_key
    data_path = tmp_path / "gait.json"
    data_path.write_bytes(DATA)
    signature = sign(DATA, key, "gait_id=demo robot=eels schema_version=1")
    sig_path = tmp_path / "tampered.minisig"
    sig_path.write_text(signature)
    assert _minisign_verifies(minisign_bin, data_path, public_path, sig_path)

    cases = _tampered_signatures(signature)
    for index in range(len(DATA)):
        flipped = bytearray(DATA)
        flipped[index] ^= 0x01
        cases.append((f"file byte {index}", signature, bytes(flipped)))
    accepted = []
    for name, text, data in cases:
        data_path.write_bytes(data)
        sig_path.write_text(text)
        ours_refused = False
        try:
            verify(data, text, key.public)
        except SignatureError:
            ours_refused = True
        theirs_refused = not _minisign_verifies(minisign_bin, data_path, public_path, sig_path)
        if not (ours_refused and theirs_refused):
            accepted.append((name, ours_refused, theirs_refused))
    assert len(cases) > 200
    assert accepted == []


def test_key_directory_selects_by_key_id(tmp_path: Path) -> None:
    first, second = generate_key(), generate_key()
    write_key_pair(first, tmp_path / "a", "first")
    write_key_pair(second, tmp_path / "a", "second")
    keys = load_trusted_keys(tmp_path / "a")
    assert set(keys) == {first.key_id, second.key_id}
    assert verify(DATA, sign(DATA, second, "c"), keys).key_id_hex == second.key_id_hex
    stranger = generate_key()
    with pytest.raises(SignatureError, match=f"key {stranger.key_id_hex}, which is not trusted"):
        verify(DATA, sign(DATA, stranger, "c"), keys)


def test_key_directory_errors(tmp_path: Path) -> None:
    with pytest.raises(SignatureError, match="does not exist"):
        load_trusted_keys(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SignatureError, match="no trusted public keys"):
        load_trusted_keys(tmp_path / "empty")
    key = generate_key()
    (tmp_path / "dup").mkdir()
    (tmp_path / "dup" / "a.pub").write_text(key.public.to_text())
    (tmp_path / "dup" / "b.pub").write_text(key.public.to_text())
    with pytest.raises(SignatureError, match="already trusted"):
        load_trusted_keys(tmp_path / "dup")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.pub").write_text("untrusted comment: x\nnot base64!\n")
    with pytest.raises(SignatureError, match=r"x\.pub: public key is not valid base64"):
        load_trusted_keys(tmp_path / "bad")


def test_comments_must_be_one_short_line() -> None:
    key = generate_key()
    with pytest.raises(SignatureError, match="one line"):
        sign(DATA, key, "two\nlines")
    with pytest.raises(SignatureError, match="1024"):
        sign(DATA, key, "x" * 1025)


def test_encrypted_and_corrupt_secret_keys_are_refused() -> None:
    text = generate_key().to_text()
    comment, blob = text.splitlines()
    raw = bytearray(base64.b64decode(blob))
    encrypted = bytearray(raw)
    encrypted[2:4] = b"Sc"
    with pytest.raises(SignatureError, match="password-encrypted"):
        SecretKey.from_text(f"{comment}\n{base64.b64encode(bytes(encrypted)).decode()}\n")
    corrupt = bytearray(raw)
    corrupt[100] ^= 0xFF  # inside the public half of the 64-byte secret key
    with pytest.raises(SignatureError, match="corrupt"):
        SecretKey.from_text(f"{comment}\n{base64.b64encode(bytes(corrupt)).decode()}\n")
    bad_checksum = bytearray(raw)
    bad_checksum[-1] ^= 0xFF
    with pytest.raises(SignatureError, match="checksum"):
        SecretKey.from_text(f"{comment}\n{base64.b64encode(bytes(bad_checksum)).decode()}\n")


def test_public_key_text_round_trip() -> None:
    public = generate_key().public
    assert PublicKey.from_text(public.to_text()) == public
    with pytest.raises(SignatureError, match="not a minisign public key"):
        PublicKey.from_text("hello")


def test_a_secret_key_open_to_group_or_others_is_refused(tmp_path: Path) -> None:
    key = generate_key()
    secret, _ = write_key_pair(key, tmp_path, "k")
    assert load_secret_key(secret).key_id == key.key_id  # 0600: fine
    for mode in (0o640, 0o604, 0o660, 0o602):
        secret.chmod(mode)
        with pytest.raises(SignatureError, match=f"mode {mode:04o}.*chmod 600"):
            load_secret_key(secret)


def test_a_trusted_key_directory_or_key_writable_by_others_is_refused(tmp_path: Path) -> None:
    key = generate_key()
    _, public = write_key_pair(key, tmp_path / "trusted", "k")
    assert set(load_trusted_keys(tmp_path / "trusted")) == {key.key_id}
    (tmp_path / "trusted").chmod(0o757)
    with pytest.raises(SignatureError, match="trusted-key directory is writable by others"):
        load_trusted_keys(tmp_path / "trusted")
    (tmp_path / "trusted").chmod(0o755)
    public.chmod(0o646)
    with pytest.raises(SignatureError, match=r"k\.pub: trusted key is writable by others"):
        load_trusted_keys(tmp_path / "trusted")


def test_revoked_keys_are_not_trusted_and_say_so(tmp_path: Path) -> None:
    kept, revoked = generate_key(), generate_key()
    write_key_pair(kept, tmp_path / "trusted", "kept")
    write_key_pair(revoked, tmp_path / "trusted", "old")
    (tmp_path / "trusted" / "revoked").write_text(
        f"# lost with the old laptop\n{revoked.key_id_hex}  # 2026-12-01\n\n"
    )
    assert load_revoked(tmp_path / "trusted") == {revoked.key_id}
    keys = load_trusted_keys(tmp_path / "trusted")
    assert set(keys) == {kept.key_id}
    signature = sign(DATA, revoked, "c")
    with pytest.raises(SignatureError, match=f"key {revoked.key_id_hex}, which is revoked"):
        verify(DATA, signature, keys, revoked=load_revoked(tmp_path / "trusted"))
    (tmp_path / "trusted" / "revoked").write_text(f"{kept.key_id_hex}\n{revoked.key_id_hex}\n")
    with pytest.raises(SignatureError, match=r"no trusted public keys .* not revoked"):
        load_trusted_keys(tmp_path / "trusted")
    (tmp_path / "trusted" / "revoked").write_text("not-a-key-id\n")
    with pytest.raises(SignatureError, match=r"revoked:1: 'not-a-key-id' is not a key id"):
        load_revoked(tmp_path / "trusted")


@pytest.mark.parametrize("odd", ["\x0c", "\x0b", "\x1c", "\x85", "\u2028"])
def test_a_trusted_comment_with_a_line_break_python_knows_still_verifies(odd: str) -> None:
    """Lines are split at "\\n" only, as minisign does: str.splitlines would break a comment
    holding a form feed or "\\u2028" and refuse a signature we wrote (found by mutation
    testing's review); CRLF files still read."""
    key = generate_key()
    text = sign(DATA, key, f"made{odd}here")
    assert verify(DATA, text, key.public).trusted_comment == f"made{odd}here"
    assert verify(DATA, text.replace("\n", "\r\n"), key.public).trusted_comment == (
        f"made{odd}here"
    )


@pytest.mark.minisign
def test_minisign_accepts_a_comment_with_a_form_feed(minisign_bin: str, tmp_path: Path) -> None:
    key = generate_key()
    _, public_path = write_key_pair(key, tmp_path, "k")
    data_path = tmp_path / "gait.json"
    data_path.write_bytes(DATA)
    sign_file(data_path, key, "form\x0cfeed")
    assert _minisign_verifies(minisign_bin, data_path, public_path, signature_path(data_path))
    assert verify_file(data_path, key.public).trusted_comment == "form\x0cfeed"


def test_a_signature_without_a_final_newline_still_verifies() -> None:
    """Only an empty last piece (the final newline) is dropped, never the last line itself."""
    key = generate_key()
    text = sign(DATA, key, "no newline at the end")
    assert text.endswith("\n")
    assert verify(DATA, text.rstrip("\n"), key.public).trusted_comment == "no newline at the end"
