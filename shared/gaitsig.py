"""Signed gait files: the trusted comment that binds a signature to one gait, robot and schema.

The studio signs ``gait.json`` into ``gait.json.minisig`` with the trusted comment
``snakegait gait_id=<id> robot=<name> schema_version=<n>``; stock ``minisign -V`` shows it.  The
robot verifies the signature against its trusted keys, *then* parses the file, and refuses a file
whose contents disagree with what the signer vouched for — so a validly signed gait for one robot
cannot be renamed into another's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from shared.errors import GaitFileError, SignatureError
from shared.gaitfile import GaitFile, check_gait_for_robot, parse_gait
from shared.minisign import PublicKey, SecretKey, Verified, sign_file, verify_file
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


def verify_gait(
    path: str | Path,
    keys: dict[bytes, PublicKey] | PublicKey,
    robot: RobotDescription,
) -> VerifiedGait:
    """Signature first, then schema, then the trusted comment, then the robot it names.

    Raises SignatureError (missing, untrusted or altered signature; comment disagrees with the
    file) or GaitFileError (schema violation; wrong robot, description hash or joints).
    """
    path = Path(path)
    verified = verify_file(path, keys)
    gait = parse_gait(path.read_bytes(), source=str(path))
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
