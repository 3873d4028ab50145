"""Minisign-compatible Ed25519 keys and detached signatures, with no binary needed.

The format (https://jedisct1.github.io/minisign/), byte for byte, as Debian's minisign 0.11
writes it:

* public key: ``"Ed" || key_id[8] || ed25519_pk[32]``, base64, under an untrusted comment line;
* secret key (unencrypted, ``minisign -G -W``): ``"Ed" || kdf "\\0\\0" || "B2" || salt[32] ||
  opslimit[8] || memlimit[8] || key_id[8] || ed25519_sk[64] || checksum[32]``;
* signature: ``"ED" || key_id[8] || Ed25519(BLAKE2b-512(file))[64]`` (the prehashed variant), then
  ``trusted comment: TEXT`` and the global signature Ed25519(signature[64] || TEXT).

Only prehashed ``ED`` signatures are accepted: the legacy ``Ed`` form signs the raw file, which
this project never produces.  The key id is shown, as minisign does, as the 8 bytes read as a
little-endian integer in upper-case hex.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import hmac
import os
import secrets
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

from shared.errors import SignatureError

KEY_ID_BYTES = 8
PUBLIC_KEY_ALG = b"Ed"
PREHASHED_SIG_ALG = b"ED"
LEGACY_SIG_ALG = b"Ed"
CHECKSUM_ALG = b"B2"
NO_KDF = b"\x00\x00"
MAX_COMMENT_BYTES = 1024
SIGNATURE_SUFFIX = ".minisig"
_SECRET_KEY_BYTES = 2 + 2 + 2 + 32 + 8 + 8 + KEY_ID_BYTES + 64 + 32


def key_id_hex(key_id: bytes) -> str:
    """Key id as minisign prints it: little-endian uint64 in upper-case hex."""
    return f"{int.from_bytes(key_id, 'little'):016X}"


def _b64decode(line: str, what: str, source: str) -> bytes:
    try:
        return base64.b64decode(line.strip(), validate=True)
    except (binascii.Error, ValueError) as exc:
        raise SignatureError(f"{source}: {what} is not valid base64") from exc


def _lines(text: str) -> list[str]:
    """Lines as minisign writes and reads them: split at "\n" only (a trailing "\r" dropped).
    ``str.splitlines`` would also split at form feeds, "\x1c" and the like, which a trusted
    comment may hold: a signature we wrote, or minisign did, would then not verify."""
    parts = text.split("\n")
    if parts and parts[-1] == "":
        parts.pop()
    return [part.removesuffix("\r") for part in parts]


def _two_lines(text: str, what: str, source: str) -> str:
    lines = _lines(text)
    if len(lines) < 2 or not lines[0].startswith("untrusted comment:"):
        raise SignatureError(f"{source}: not a minisign {what} (no 'untrusted comment:' line)")
    return lines[1]


def _check_comment(comment: str, what: str) -> bytes:
    raw = comment.encode("utf-8")
    if "\n" in comment or "\r" in comment:
        raise SignatureError(f"{what} must be one line")
    if len(raw) > MAX_COMMENT_BYTES:
        raise SignatureError(f"{what} is {len(raw)} bytes; minisign allows {MAX_COMMENT_BYTES}")
    return raw


@dataclass(frozen=True)
class PublicKey:
    """An Ed25519 public key with its minisign key id."""

    key_id: bytes
    key: bytes

    def __post_init__(self) -> None:
        if len(self.key_id) != KEY_ID_BYTES or len(self.key) != 32:
            raise SignatureError("a public key is an 8-byte key id and 32 key bytes")

    @property
    def key_id_hex(self) -> str:
        return key_id_hex(self.key_id)

    @classmethod
    def from_text(cls, text: str, source: str = "<public key>") -> PublicKey:
        """Parse a ``.pub`` file's text; raises SignatureError."""
        raw = _b64decode(_two_lines(text, "public key", source), "public key", source)
        if len(raw) != 2 + KEY_ID_BYTES + 32 or raw[:2] != PUBLIC_KEY_ALG:
            raise SignatureError(f"{source}: not an Ed25519 minisign public key")
        return cls(key_id=raw[2:10], key=raw[10:])

    def to_text(self) -> str:
        blob = base64.b64encode(PUBLIC_KEY_ALG + self.key_id + self.key).decode("ascii")
        return f"untrusted comment: minisign public key {self.key_id_hex}\n{blob}\n"


@dataclass(frozen=True)
class SecretKey:
    """An unencrypted Ed25519 signing key (32-byte seed) with its minisign key id."""

    key_id: bytes
    seed: bytes

    def __post_init__(self) -> None:
        if len(self.key_id) != KEY_ID_BYTES or len(self.seed) != 32:
            raise SignatureError("a secret key is an 8-byte key id and a 32-byte seed")

    @property
    def key_id_hex(self) -> str:
        return key_id_hex(self.key_id)

    @property
    def public(self) -> PublicKey:
        pk = (
            Ed25519PrivateKey.from_private_bytes(self.seed)
            .public_key()
            .public_bytes(Encoding.Raw, PublicFormat.Raw)
        )
        return PublicKey(key_id=self.key_id, key=pk)

    def _checksum(self) -> bytes:
        sk = self.seed + self.public.key
        return hashlib.blake2b(PUBLIC_KEY_ALG + self.key_id + sk, digest_size=32).digest()

    @classmethod
    def from_text(cls, text: str, source: str = "<secret key>") -> SecretKey:
        """Parse an unencrypted minisign secret key file (ours or ``minisign -G -W``'s)."""
        raw = _b64decode(_two_lines(text, "secret key", source), "secret key", source)
        if len(raw) != _SECRET_KEY_BYTES or raw[:2] != PUBLIC_KEY_ALG:
            raise SignatureError(f"{source}: not an Ed25519 minisign secret key")
        if raw[2:4] != NO_KDF:
            raise SignatureError(
                f"{source}: the secret key is password-encrypted; snakegait reads only "
                "unencrypted keys (minisign -G -W, or snakegait-studio keygen)"
            )
        key_id, sk, checksum = raw[54:62], raw[62:126], raw[126:158]
        key = cls(key_id=key_id, seed=sk[:32])
        if key.public.key != sk[32:]:
            raise SignatureError(f"{source}: secret key is corrupt (public half does not match)")
        # minisign 0.11 leaves the checksum zero in unencrypted keys; check it when it is set.
        if any(checksum) and not hmac.compare_digest(checksum, key._checksum()):
            raise SignatureError(f"{source}: secret key checksum does not match")
        return key

    def to_text(self) -> str:
        sk = self.seed + self.public.key
        raw = (
            PUBLIC_KEY_ALG
            + NO_KDF
            + CHECKSUM_ALG
            + bytes(32 + 8 + 8)
            + self.key_id
            + sk
            + self._checksum()
        )
        blob = base64.b64encode(raw).decode("ascii")
        return f"untrusted comment: minisign secret key {self.key_id_hex}\n{blob}\n"


def generate_key() -> SecretKey:
    """A fresh key pair from the OS random source."""
    return SecretKey(key_id=secrets.token_bytes(KEY_ID_BYTES), seed=secrets.token_bytes(32))


def write_key_pair(key: SecretKey, directory: str | Path, name: str) -> tuple[Path, Path]:
    """Write ``NAME.key`` (mode 0600, created exclusively) and ``NAME.pub``; return both paths.

    Refuses (SignatureError) to overwrite an existing key file.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    secret_path, public_path = directory / f"{name}.key", directory / f"{name}.pub"
    for path in (secret_path, public_path):
        if path.exists():
            raise SignatureError(f"{path}: exists; refusing to overwrite a key")
    fd = os.open(secret_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as handle:
        handle.write(key.to_text())
    public_path.write_text(key.public.to_text(), encoding="ascii")
    return secret_path, public_path


def load_secret_key(path: str | Path) -> SecretKey:
    """The secret key at ``path``; raises SignatureError when it is unreadable, malformed, or
    open to group or others (any of the mode's 0o077 bits): a key others can read is no secret,
    so it is refused before it is read, as ssh refuses such a key."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise SignatureError(f"{path}: cannot read secret key: {exc}") from exc
    if mode & 0o077:
        raise SignatureError(
            f"{path}: secret key is open to group or others (mode {stat.S_IMODE(mode):04o}); "
            f"make it private with: chmod 600 {path}"
        )
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise SignatureError(f"{path}: cannot read secret key: {exc}") from exc
    return SecretKey.from_text(text, source=str(path))


def load_public_key(path: str | Path) -> PublicKey:
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise SignatureError(f"{path}: cannot read public key: {exc}") from exc
    return PublicKey.from_text(text, source=str(path))


REVOKED_FILE = "revoked"


def load_revoked(directory: str | Path) -> frozenset[bytes]:
    """Key ids listed in ``DIRECTORY/revoked`` (one per line as minisign prints them, 16 hex
    digits; ``#`` starts a comment); none when the file is absent.  Raises SignatureError on a
    line that is not a key id."""
    path = Path(directory) / REVOKED_FILE
    if not path.exists():
        return frozenset()
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SignatureError(f"{path}: cannot read the revoked-key list: {exc}") from exc
    revoked = set()
    for number, line in enumerate(lines, 1):
        word = line.split("#", 1)[0].strip()
        if not word:
            continue
        if len(word) != 2 * KEY_ID_BYTES or any(c not in "0123456789abcdefABCDEF" for c in word):
            raise SignatureError(f"{path}:{number}: {word!r} is not a key id (16 hex digits)")
        revoked.add(int(word, 16).to_bytes(KEY_ID_BYTES, "little"))
    return frozenset(revoked)


def load_trusted_keys(directory: str | Path) -> dict[bytes, PublicKey]:
    """Every ``*.pub`` in a directory, by key id, less the ids in its ``revoked`` list.

    Raises SignatureError on a directory (or key file) that others may write — anyone could
    then add a key of their own — an unreadable key, a repeated id, or no key left."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SignatureError(f"{directory}: trusted-key directory does not exist")
    _refuse_writable_by_others(directory, "trusted-key directory")
    revoked = load_revoked(directory)
    keys: dict[bytes, PublicKey] = {}
    for path in sorted(directory.glob("*.pub")):
        _refuse_writable_by_others(path, "trusted key")
        key = load_public_key(path)
        if key.key_id in revoked:
            continue
        if key.key_id in keys:
            raise SignatureError(f"{path}: key id {key.key_id_hex} is already trusted")
        keys[key.key_id] = key
    if not keys:
        what = " that are not revoked" if revoked else ""
        raise SignatureError(f"{directory}: no trusted public keys (*.pub){what} in it")
    return keys


def _refuse_writable_by_others(path: Path, what: str) -> None:
    mode = path.stat().st_mode
    if mode & stat.S_IWOTH:
        raise SignatureError(
            f"{path}: {what} is writable by others (mode {stat.S_IMODE(mode):04o}); "
            f"fix it with: chmod o-w {path}"
        )


def sign(
    data: bytes,
    key: SecretKey,
    trusted_comment: str,
    untrusted_comment: str = "signature from snakegait secret key",
) -> str:
    """A detached prehashed (``ED``) minisign signature of ``data``, as the ``.minisig`` text."""
    trusted = _check_comment(trusted_comment, "trusted comment")
    _check_comment(untrusted_comment, "untrusted comment")
    private = Ed25519PrivateKey.from_private_bytes(key.seed)
    signature = private.sign(hashlib.blake2b(data, digest_size=64).digest())
    global_signature = private.sign(signature + trusted)
    line = base64.b64encode(PREHASHED_SIG_ALG + key.key_id + signature).decode("ascii")
    return (
        f"untrusted comment: {untrusted_comment}\n{line}\n"
        f"trusted comment: {trusted_comment}\n"
        f"{base64.b64encode(global_signature).decode('ascii')}\n"
    )


@dataclass(frozen=True)
class Verified:
    """A signature that verified: which trusted key made it, and its trusted comment."""

    key_id_hex: str
    trusted_comment: str


def verify(
    data: bytes,
    signature_text: str,
    keys: Mapping[bytes, PublicKey] | PublicKey,
    source: str = "<signature>",
    revoked: frozenset[bytes] = frozenset(),
) -> Verified:
    """Check a ``.minisig`` against trusted keys (the key id selects one, never a ``revoked``
    one); raises SignatureError."""
    lines = _lines(signature_text)
    if len(lines) < 4 or not lines[0].startswith("untrusted comment:"):
        raise SignatureError(f"{source}: not a minisign signature (need 4 lines)")
    if not lines[2].startswith("trusted comment: "):
        raise SignatureError(f"{source}: line 3 must start with 'trusted comment: '")
    raw = _b64decode(lines[1], "signature", source)
    if len(raw) != 2 + KEY_ID_BYTES + 64:
        raise SignatureError(f"{source}: signature has {len(raw)} bytes, expected 74")
    algorithm, key_id, signature = raw[:2], raw[2:10], raw[10:]
    if algorithm == LEGACY_SIG_ALG:
        raise SignatureError(f"{source}: legacy (non-prehashed) signature refused; sign with ED")
    if algorithm != PREHASHED_SIG_ALG:
        raise SignatureError(f"{source}: unknown signature algorithm {algorithm!r}")
    if key_id in revoked:
        raise SignatureError(f"{source}: signed by key {key_id_hex(key_id)}, which is revoked")
    trusted = {keys.key_id: keys} if isinstance(keys, PublicKey) else keys
    public = trusted.get(key_id)
    if public is None:
        raise SignatureError(f"{source}: signed by key {key_id_hex(key_id)}, which is not trusted")
    verifier = Ed25519PublicKey.from_public_bytes(public.key)
    try:
        verifier.verify(signature, hashlib.blake2b(data, digest_size=64).digest())
    except InvalidSignature:
        raise SignatureError(f"{source}: signature does not match the file") from None
    comment = lines[2][len("trusted comment: ") :]
    global_signature = _b64decode(lines[3], "global signature", source)
    try:
        verifier.verify(global_signature, signature + comment.encode("utf-8"))
    except InvalidSignature:
        raise SignatureError(f"{source}: trusted comment was altered (global signature)") from None
    return Verified(key_id_hex=public.key_id_hex, trusted_comment=comment)


def signature_path(path: str | Path) -> Path:
    """``FILE.minisig`` beside ``FILE``."""
    path = Path(path)
    return path.with_name(path.name + SIGNATURE_SUFFIX)


def sign_file(path: str | Path, key: SecretKey, trusted_comment: str) -> Path:
    """Sign a file; write and return its ``.minisig`` beside it."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SignatureError(f"{path}: cannot read file to sign: {exc}") from exc
    target = signature_path(path)
    target.write_text(sign(data, key, trusted_comment), encoding="utf-8")
    return target


def verify_file(path: str | Path, keys: Mapping[bytes, PublicKey] | PublicKey) -> Verified:
    """Verify ``FILE`` against ``FILE.minisig``; raises SignatureError (missing, untrusted, bad)."""
    path = Path(path)
    sig_path = signature_path(path)
    try:
        data = path.read_bytes()
        signature_text = sig_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SignatureError(f"cannot read {path} or its signature: {exc}") from exc
    return verify(data, signature_text, keys, source=str(sig_path))
