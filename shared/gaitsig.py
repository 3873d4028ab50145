"""Signed gait files: the trusted comment that binds a signature to one gait, robot and schema.

The studio signs ``gait.json`` into ``gait.json.minisig`` with the trusted comment
``snakegait gait_id=<id> robot=<name> schema_version=<n>``; stock ``minisign -V`` shows it.  The
robot reads the file *once*, verifies the signature over those bytes against its trusted keys,
*then* parses the same bytes (what runs is exactly what was signed, even if the file changes on
disk meanwhile), and refuses a file whose contents disagree with what the signer vouched for —
so a validly signed gait for one robot cannot be renamed into another's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from shared.errors import GaitFileError, SignatureError
from shared.gaitfile import GaitFile, check_gait_for_robot, parse_gait
from shared.minisign import PublicKey, SecretKey, Verified, sign_file, signature_path, verify
from shared.robot import RobotDescription

COMMENT_PREFIX = "snakegait"


def trusted_comment_for(gait: GaitFile) -> str:
    """The trusted comment a signature of ``gait`` carries."""
    return (
        f"{COMMENT_PREFIX} gait_id={gait.gait_id} robot={gait.robot.name} "
        f"schema_version={gait.schema_version}"
    )


def parse_trusted_comment(comment: str) -> dict[str, str]:
    """``{"gait_id": ..., "robot": ..., "schema_version": ...}``; raises SignatureError."""
    words = comment.split()
    if not words or words[0] != COMMENT_PREFIX:
        raise SignatureError(f"trusted comment {comment!r} is not a snakegait gait signature")
    fields = dict(word.split("=", 1) for word in words[1:] if "=" in word)
    missing = {"gait_id", "robot", "schema_version"} - set(fields)
    if missing:
        raise SignatureError(f"trusted comment lacks {', '.join(sorted(missing))}")
    return fields


def sign_gait(path: str | Path, key: SecretKey) -> Path:
    """Validate the gait at ``path`` and sign it; returns the ``.minisig`` path."""
    path = Path(path)
    gait = parse_gait(path.read_bytes(), source=str(path))
    return sign_file(path, key, trusted_comment_for(gait))


@dataclass(frozen=True)
class VerifiedGait:
    gait: GaitFile
    signature: Verified


def read_once(path: Path, max_bytes: int | None = None) -> bytes:
    """The file's bytes from one open; raises GaitFileError when it cannot be read or holds
    more than ``max_bytes`` (then only ``max_bytes + 1`` are ever read)."""
    try:
        with path.open("rb") as handle:
            data = handle.read() if max_bytes is None else handle.read(max_bytes + 1)
    except OSError as exc:
        raise GaitFileError(f"{path}: cannot read gait file: {exc.strerror or exc}") from exc
    if max_bytes is not None and len(data) > max_bytes:
        raise GaitFileError(f"{path}: over {max_bytes} bytes; a gait file is at most that")
    return data


def verify_gait(
    path: str | Path,
    keys: dict[bytes, PublicKey] | PublicKey,
    robot: RobotDescription,
    max_bytes: int | None = None,
    revoked: frozenset[bytes] = frozenset(),
) -> VerifiedGait:
    """Read once, then signature, schema, the trusted comment and the robot it names, all
    over the bytes read.

    Raises SignatureError (missing, untrusted or altered signature; comment disagrees with the
    file) or GaitFileError (unreadable or over ``max_bytes``; schema violation; wrong robot,
    description hash or joints).
    """
    path = Path(path)
    data = read_once(path, max_bytes)
    sig_path = signature_path(path)
    try:
        signature_text = sig_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SignatureError(f"cannot read the signature {sig_path}: {exc}") from exc
    return verify_gait_bytes(data, signature_text, keys, robot, str(path), revoked)


def verify_gait_bytes(
    data: bytes,
    signature_text: str,
    keys: dict[bytes, PublicKey] | PublicKey,
    robot: RobotDescription,
    source: str = "<gait>",
    revoked: frozenset[bytes] = frozenset(),
) -> VerifiedGait:
    """:func:`verify_gait` on bytes already read (the signature checked over ``data`` itself,
    then ``data`` parsed)."""
    path = source
    verified = verify(data, signature_text, keys, f"{source}.minisig", revoked)
    gait = parse_gait(data, source=source)
    vouched = parse_trusted_comment(verified.trusted_comment)
    actual = {
        "gait_id": gait.gait_id,
        "robot": gait.robot.name,
        "schema_version": str(gait.schema_version),
    }
    for field, value in actual.items():
        if vouched[field] != value:
            raise SignatureError(
                f"{path}: signed for {field}={vouched[field]}, but the file says {value}"
            )
    try:
        check_gait_for_robot(gait, robot)
    except GaitFileError as exc:
        raise GaitFileError(f"{path}: {exc}") from exc
    return VerifiedGait(gait=gait, signature=verified)
