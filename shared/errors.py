"""The exception tree of ``shared``: one base, one class per contract.

Every message names the file, field or joint at fault and the limit it broke.
"""

from __future__ import annotations

from pydantic import ValidationError


class SnakegaitError(Exception):
    """Base of every error the snakegait contracts raise."""


class RobotDescriptionError(SnakegaitError, ValueError):
    """A robot description is missing, unreadable or violates the description schema."""


class GaitFileError(SnakegaitError, ValueError):
    """A gait file is unreadable, violates the schema, or does not fit the robot it names."""


class SignatureError(SnakegaitError):
    """A minisign key or signature is malformed, untrusted or does not verify."""


class MitCodecError(SnakegaitError, ValueError):
    """A value cannot be encoded in, or bytes cannot be decoded from, an MIT actuator frame."""


class ImuCodecError(SnakegaitError, ValueError):
    """Bytes that are not a sensor frame (IMU or position), or a value of the wrong shape."""


def printable(text: str) -> str:
    """``text`` with every control or non-printable character escaped (``\\n``, ``\\x91``): a
    field name or value from a hostile file must not break an error message's one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def one_line(source: str, error: ValidationError) -> str:
    """``source: field.path: reason`` for the first error of a pydantic validation (one line,
    whatever the file's field names hold)."""
    first = error.errors()[0]
    location = ".".join(printable(str(part)) for part in first["loc"]) or "(top level)"
    more = f" (and {error.error_count() - 1} more)" if error.error_count() > 1 else ""
    return f"{printable(source)}: {location}: {printable(first['msg'])}{more}"
