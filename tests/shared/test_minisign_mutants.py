"""Tests written to kill mutmut survivors in ``shared/minisign.py`` (benchmarks/mutation.py).

Each group pins a documented behaviour the older tests (``test_minisign.py``) left loose: the
byte layouts of minisign's public keys, secret keys and signatures, built here from the format
description rather than from our own writer; that every refusal is one line opening with the
file (or the default ``<public key>``, ``<secret key>``, ``<signature>``) at fault and saying
what is wrong; the edges of the comment limits; the revoked-key list's syntax; and that key
files are ASCII and ``.minisig`` files UTF-8 whatever the process's locale.  Survivors that no
input can tell from the original are argued in
``benchmarks/mutation_equivalent_minisign.toml``.
"""

from __future__ import annotations

import base64
import hashlib
import locale
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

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

DATA = b'{"gait_id": "demo", "robot": "eels"}\n'
KEY_ID = bytes.fromhex("0102030405060708")
SEED = bytes(range(32))


def b64(raw: bytes) -> str:
    return base64.b64encode(raw).decode("ascii")


def ed25519_public(seed: bytes) -> bytes:
    private = Ed25519PrivateKey.from_private_bytes(seed)
    return private.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def key_file_text(raw: bytes, comment: str = "minisign key") -> str:
    """A minisign key file: an untrusted comment line, then the base64 of ``raw``."""
    return f"untrusted comment: {comment}\n{b64(raw)}\n"


def public_blob(key_id: bytes = KEY_ID, seed: bytes = SEED) -> bytes:
    """``"Ed" || key_id[8] || ed25519_pk[32]``, as minisign's ``.pub`` holds it."""
    return b"Ed" + key_id + ed25519_public(seed)


def secret_blob(checksum: bytes = bytes(32), kdf: bytes = b"\x00\x00") -> bytes:
    """minisign's unencrypted secret key: ``"Ed" || kdf || "B2" || salt[32] || opslimit[8] ||
    memlimit[8] || key_id[8] || ed25519_sk[64] || checksum[32]`` (salt and limits unused)."""
    sk = SEED + ed25519_public(SEED)
    return b"Ed" + kdf + b"B2" + bytes(32 + 8 + 8) + KEY_ID + sk + checksum


def spec_checksum() -> bytes:
    """minisign's secret key checksum: BLAKE2b-256 of ``"Ed" || key_id || ed25519_sk``."""
    sk = SEED + ed25519_public(SEED)
    return hashlib.blake2b(b"Ed" + KEY_ID + sk, digest_size=32).digest()


def insert_junk(line: str) -> str:
    """``line`` with a character outside the base64 alphabet in its middle."""
    middle = len(line) // 2
    return line[:middle] + "*" + line[middle:]


def refused(message: str) -> pytest.RaisesExc[SignatureError]:
    """Expect a SignatureError whose whole message matches the regular expression."""
    return pytest.raises(SignatureError, match=rf"^{message}$")


def write_private(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    path.chmod(0o600)
    return path


@pytest.fixture
def c_locale() -> Iterator[None]:
    """The C locale (ASCII), as a service started without LANG may run under."""
    previous = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")
    try:
        yield
    finally:
        locale.setlocale(locale.LC_CTYPE, previous)


# --- Public keys --------------------------------------------------------------------------


def test_a_public_key_is_ed_then_key_id_then_key() -> None:
    key = PublicKey.from_text(key_file_text(public_blob()))
    assert key == PublicKey(key_id=KEY_ID, key=ed25519_public(SEED))


def test_a_public_key_line_with_characters_outside_base64_is_refused() -> None:
    line = b64(public_blob())
    text = f"untrusted comment: k\n{insert_junk(line)}\n"
    with refused("k.pub: public key is not valid base64"):
        PublicKey.from_text(text, source="k.pub")


@pytest.mark.parametrize(
    "text",
    [
        f"comment: k\n{b64(public_blob())}\n",  # two lines, but no untrusted comment
        "untrusted comment: k\n",  # the comment, but no key line
        b64(public_blob()),  # the key line alone
    ],
    ids=["other-first-line", "comment-only", "key-line-only"],
)
def test_a_public_key_needs_an_untrusted_comment_then_a_key_line(text: str) -> None:
    with refused(r"k\.pub: not a minisign public key \(no 'untrusted comment:' line\)"):
        PublicKey.from_text(text, source="k.pub")


@pytest.mark.parametrize(
    "raw",
    [
        b"ED" + public_blob()[2:],  # the signature's algorithm tag, not a key's
        public_blob()[:-1],
        public_blob() + b"\x00",
    ],
    ids=["tag-ED", "41-bytes", "43-bytes"],
)
def test_a_public_key_of_another_algorithm_or_length_is_refused(raw: bytes) -> None:
    with refused(r"k\.pub: not an Ed25519 minisign public key"):
        PublicKey.from_text(key_file_text(raw), source="k.pub")


def test_public_key_errors_name_the_default_source_when_none_is_given() -> None:
    with refused(r"<public key>: not an Ed25519 minisign public key"):
        PublicKey.from_text(key_file_text(b"Ed" + bytes(8)))


@pytest.mark.parametrize(
    ("key_id", "key"),
    [(bytes(7), bytes(32)), (bytes(8), bytes(31)), (bytes(8), bytes(33)), (bytes(9), bytes(32))],
    ids=["id-7", "key-31", "key-33", "id-9"],
)
def test_a_public_key_is_an_8_byte_id_and_32_key_bytes(key_id: bytes, key: bytes) -> None:
    with refused("a public key is an 8-byte key id and 32 key bytes"):
        PublicKey(key_id=key_id, key=key)


# --- Secret keys --------------------------------------------------------------------------


def test_a_secret_key_with_minisigns_zero_checksum_is_read() -> None:
    key = SecretKey.from_text(key_file_text(secret_blob()))
    assert key == SecretKey(key_id=KEY_ID, seed=SEED)


def test_a_secret_key_checksum_is_blake2b_of_tag_key_id_and_secret_key() -> None:
    key = SecretKey.from_text(key_file_text(secret_blob(checksum=spec_checksum())))
    assert key == SecretKey(key_id=KEY_ID, seed=SEED)
    written = base64.b64decode(key.to_text().splitlines()[1])
    assert written == secret_blob(checksum=spec_checksum())


@pytest.mark.parametrize(
    ("key_id", "seed"),
    [(bytes(7), bytes(32)), (bytes(8), bytes(31)), (bytes(8), bytes(64)), (bytes(9), bytes(32))],
    ids=["id-7", "seed-31", "seed-64", "id-9"],
)
def test_a_secret_key_is_an_8_byte_id_and_a_32_byte_seed(key_id: bytes, seed: bytes) -> None:
    with refused("a secret key is an 8-byte key id and a 32-byte seed"):
        SecretKey(key_id=key_id, seed=seed)


@pytest.mark.parametrize(
    "text",
    [f"comment: k\n{b64(secret_blob())}\n", "untrusted comment: k\n"],
    ids=["other-first-line", "comment-only"],
)
def test_a_secret_key_needs_an_untrusted_comment_then_a_key_line(text: str) -> None:
    with refused(r"k\.key: not a minisign secret key \(no 'untrusted comment:' line\)"):
        SecretKey.from_text(text, source="k.key")


def test_a_secret_key_line_with_characters_outside_base64_is_refused() -> None:
    text = f"untrusted comment: k\n{insert_junk(b64(secret_blob()))}\n"
    with refused(r"k\.key: secret key is not valid base64"):
        SecretKey.from_text(text, source="k.key")


@pytest.mark.parametrize(
    "raw",
    [b"ED" + secret_blob()[2:], secret_blob()[:-1], secret_blob() + b"\x00", public_blob()],
    ids=["tag-ED", "157-bytes", "159-bytes", "a-public-key"],
)
def test_a_secret_key_of_another_algorithm_or_length_is_refused(raw: bytes) -> None:
    with refused(r"k\.key: not an Ed25519 minisign secret key"):
        SecretKey.from_text(key_file_text(raw), source="k.key")


def test_secret_key_errors_name_the_default_source_when_none_is_given() -> None:
    with refused(r"<secret key>: not an Ed25519 minisign secret key"):
        SecretKey.from_text(key_file_text(public_blob()))


def test_an_encrypted_secret_key_is_refused_with_the_commands_that_make_a_readable_one() -> None:
    text = key_file_text(secret_blob(kdf=b"Sc"))
    with refused(
        r"k\.key: the secret key is password-encrypted; snakegait reads only unencrypted keys "
        r"\(minisign -G -W, or snakegait-studio keygen\)"
    ):
        SecretKey.from_text(text, source="k.key")


# --- Key files ----------------------------------------------------------------------------


def test_write_key_pair_creates_missing_directories(tmp_path: Path) -> None:
    key = generate_key()
    secret_path, public_path = write_key_pair(key, tmp_path / "new" / "keys", "studio")
    assert load_secret_key(secret_path) == key
    assert load_public_key(public_path) == key.public


def test_a_missing_secret_key_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "missing.key"
    with refused(rf"{re.escape(str(path))}: cannot read secret key: .*"):
        load_secret_key(path)


def test_a_secret_key_file_that_is_not_ascii_is_refused_naming_it(tmp_path: Path) -> None:
    path = write_private(tmp_path / "k.key", key_file_text(secret_blob(), comment="clé"))
    with refused(rf"{re.escape(str(path))}: cannot read secret key: .*"):
        load_secret_key(path)


def test_a_malformed_secret_key_file_is_refused_naming_it(tmp_path: Path) -> None:
    path = write_private(tmp_path / "k.key", key_file_text(public_blob()))
    with refused(rf"{re.escape(str(path))}: not an Ed25519 minisign secret key"):
        load_secret_key(path)


def test_a_public_key_file_that_is_not_ascii_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "k.pub"
    path.write_text(key_file_text(public_blob(), comment="clé"), encoding="utf-8")
    with refused(rf"{re.escape(str(path))}: cannot read public key: .*"):
        load_public_key(path)


# --- The revoked-key list -----------------------------------------------------------------


def write_revoked(directory: Path, text: str) -> Path:
    directory.mkdir(exist_ok=True)
    path = directory / "revoked"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_revoked_list_that_is_not_ascii_is_refused_naming_it(tmp_path: Path) -> None:
    key = generate_key()
    path = write_revoked(tmp_path, f"{key.key_id_hex}  # clé perdue\n")
    with refused(rf"{re.escape(str(path))}: cannot read the revoked-key list: .*"):
        load_revoked(tmp_path)


def test_a_comment_runs_from_the_first_hash_to_the_end_of_the_line(tmp_path: Path) -> None:
    key = generate_key()
    write_revoked(tmp_path, f"{key.key_id_hex} # lost # with the old laptop\n")
    assert load_revoked(tmp_path) == {key.key_id}


def test_key_ids_are_read_in_either_case(tmp_path: Path) -> None:
    key = generate_key()
    write_revoked(tmp_path, f"{key.key_id_hex.lower()}\n")
    assert load_revoked(tmp_path) == {key.key_id}


@pytest.mark.parametrize(
    "word",
    ["0123456789ABCDE", "0123456789ABCDEF0", "0123456789ABCDEX", "0123456789abcdeg"],
    ids=["15-digits", "17-digits", "X", "g"],
)
def test_a_revoked_line_that_is_not_16_hex_digits_is_refused(tmp_path: Path, word: str) -> None:
    path = write_revoked(tmp_path, f"# list\n{word}  # a comment\n")
    with refused(rf"{re.escape(str(path))}:2: '{word}' is not a key id \(16 hex digits\)"):
        load_revoked(tmp_path)


def test_a_revoked_key_sorted_first_does_not_hide_the_keys_after_it(tmp_path: Path) -> None:
    old, new = generate_key(), generate_key()
    write_key_pair(old, tmp_path, "a-old")
    write_key_pair(new, tmp_path, "b-new")
    write_revoked(tmp_path, f"{old.key_id_hex}\n")
    assert set(load_trusted_keys(tmp_path)) == {new.key_id}


def test_an_empty_key_directory_says_only_that_it_has_no_keys(tmp_path: Path) -> None:
    with refused(rf"{re.escape(str(tmp_path))}: no trusted public keys \(\*\.pub\) in it"):
        load_trusted_keys(tmp_path)


def test_a_key_directory_whose_keys_are_all_revoked_says_so(tmp_path: Path) -> None:
    key = generate_key()
    write_key_pair(key, tmp_path, "k")
    write_revoked(tmp_path, f"{key.key_id_hex}\n")
    with refused(
        rf"{re.escape(str(tmp_path))}: no trusted public keys \(\*\.pub\) that are not revoked "
        "in it"
    ):
        load_trusted_keys(tmp_path)


# --- Signing and comments -----------------------------------------------------------------


def test_a_signature_says_in_its_untrusted_comment_that_snakegait_made_it() -> None:
    first_line = sign(DATA, generate_key(), "c").splitlines()[0]
    assert first_line == "untrusted comment: signature from snakegait secret key"


@pytest.mark.parametrize("text", ["two\nlines", "carriage\rreturn", "both\r\n"])
def test_a_comment_of_more_than_one_line_is_refused_naming_which(text: str) -> None:
    key = generate_key()
    with refused("trusted comment must be one line"):
        sign(DATA, key, text)
    with refused("untrusted comment must be one line"):
        sign(DATA, key, "c", untrusted_comment=text)


def test_a_comment_of_1024_bytes_is_allowed_and_of_1025_refused() -> None:
    key = generate_key()
    longest = "é" * 512  # 1024 bytes of UTF-8: the limit counts bytes, not characters
    signature = sign(DATA, key, longest, untrusted_comment=longest)
    assert verify(DATA, signature, key.public).trusted_comment == longest
    with refused("trusted comment is 1025 bytes; minisign allows 1024"):
        sign(DATA, key, longest + "x")
    with refused("untrusted comment is 1025 bytes; minisign allows 1024"):
        sign(DATA, key, "c", untrusted_comment=longest + "x")


# --- Verification -------------------------------------------------------------------------


def signature_lines(key: SecretKey, comment: str = "c") -> list[str]:
    return sign(DATA, key, comment).splitlines()


def test_signature_errors_name_the_default_source_when_none_is_given() -> None:
    key = generate_key()
    with refused(r"<signature>: not a minisign signature \(need 4 lines\)"):
        verify(DATA, "\n".join(signature_lines(key)[:3]), key.public)


def test_a_signature_must_open_with_an_untrusted_comment() -> None:
    key = generate_key()
    lines = signature_lines(key)
    text = "\n".join(["comment: c", *lines[1:]]) + "\n"
    with refused(r"s\.minisig: not a minisign signature \(need 4 lines\)"):
        verify(DATA, text, key.public, source="s.minisig")


def test_a_signature_without_its_global_signature_line_is_refused() -> None:
    key = generate_key()
    text = "\n".join(signature_lines(key)[:3]) + "\n"
    with refused(r"s\.minisig: not a minisign signature \(need 4 lines\)"):
        verify(DATA, text, key.public, source="s.minisig")


def test_line_three_must_be_the_trusted_comment() -> None:
    key = generate_key()
    untrusted, line, _, global_line = signature_lines(key)
    text = f"{untrusted}\n{line}\nuntrusted comment: c\n{global_line}\n"
    with refused(r"s\.minisig: line 3 must start with 'trusted comment: '"):
        verify(DATA, text, key.public, source="s.minisig")


def test_a_signature_line_with_characters_outside_base64_is_refused() -> None:
    key = generate_key()
    untrusted, line, trusted, global_line = signature_lines(key)
    text = f"{untrusted}\n{insert_junk(line)}\n{trusted}\n{global_line}\n"
    with refused(r"s\.minisig: signature is not valid base64"):
        verify(DATA, text, key.public, source="s.minisig")


def test_a_global_signature_with_characters_outside_base64_is_refused() -> None:
    key = generate_key()
    untrusted, line, trusted, global_line = signature_lines(key)
    text = f"{untrusted}\n{line}\n{trusted}\n{insert_junk(global_line)}\n"
    with refused(r"s\.minisig: global signature is not valid base64"):
        verify(DATA, text, key.public, source="s.minisig")


def test_a_signature_line_is_74_bytes() -> None:
    key = generate_key()
    untrusted, line, trusted, global_line = signature_lines(key)
    short = b64(base64.b64decode(line)[:-1])
    text = f"{untrusted}\n{short}\n{trusted}\n{global_line}\n"
    with refused(r"s\.minisig: signature has 73 bytes, expected 74"):
        verify(DATA, text, key.public, source="s.minisig")


def test_an_unknown_signature_algorithm_is_refused_naming_it() -> None:
    key = generate_key()
    untrusted, line, trusted, global_line = signature_lines(key)
    other = b64(b"EX" + base64.b64decode(line)[2:])
    text = f"{untrusted}\n{other}\n{trusted}\n{global_line}\n"
    with refused(r"s\.minisig: unknown signature algorithm b'EX'"):
        verify(DATA, text, key.public, source="s.minisig")


# --- Signed files -------------------------------------------------------------------------


def test_signing_a_missing_file_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "missing.json"
    with refused(rf"{re.escape(str(path))}: cannot read file to sign: .*"):
        sign_file(path, generate_key(), "c")


def test_verifying_a_file_without_its_signature_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "gait.json"
    path.write_bytes(DATA)
    with refused(rf"cannot read {re.escape(str(path))} or its signature: .*"):
        verify_file(path, generate_key().public)


def test_a_bad_signature_file_is_refused_naming_the_signature_file(tmp_path: Path) -> None:
    path = tmp_path / "gait.json"
    path.write_bytes(DATA)
    signature_path(path).write_text("untrusted comment: c\n", encoding="utf-8")
    sig = re.escape(str(signature_path(path)))
    with refused(rf"{sig}: not a minisign signature \(need 4 lines\)"):
        verify_file(path, generate_key().public)


@pytest.mark.usefixtures("c_locale")
def test_sign_file_writes_utf_8_whatever_the_locale(tmp_path: Path) -> None:
    key = generate_key()
    path = tmp_path / "gait.json"
    path.write_bytes(DATA)
    sig_path = sign_file(path, key, "gait_id=démo")
    text = sig_path.read_bytes().decode("utf-8")
    assert verify(DATA, text, key.public).trusted_comment == "gait_id=démo"


@pytest.mark.usefixtures("c_locale")
def test_verify_file_reads_utf_8_whatever_the_locale(tmp_path: Path) -> None:
    key = generate_key()
    path = tmp_path / "gait.json"
    path.write_bytes(DATA)
    signature_path(path).write_bytes(sign(DATA, key, "gait_id=démo").encode("utf-8"))
    assert verify_file(path, key.public).trusted_comment == "gait_id=démo"
