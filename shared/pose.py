"""The position source's frame on the bus: pure encode / decode, no I/O (``shared/sensors.dbc``).

One standard 8-byte frame per fix, on the description's ``pose.can_id``, big-endian::

    x 24 | y 24 | seq 8 | reserved 8

x and y are the virtual chassis origin in the ground plane of the localization frame (whose
yaw is taken to agree with the IMU's), signed codes of 1 mm (±8,388 m).  The most negative code
(−2²³) means **not available** and decodes to NaN.  ``seq`` counts fixes; a receiver rejects a
fix whose counter did not move.  Values are rounded to the nearest code and saturated.
"""

from __future__ import annotations

import math

from shared.errors import ImuCodecError

FRAME_BYTES = 8
BITS = 24
LSB = 0.001  # m per code
NA = -(1 << (BITS - 1))
_TOP = (1 << (BITS - 1)) - 1


def _code(value: float) -> int:
    if math.isnan(value):
        return NA
    return int(max(-_TOP, min(_TOP, math.floor(value / LSB + 0.5))))


def encode_position(x: float, y: float, seq: int) -> bytes:
    """The frame of the fix (x, y) m with counter ``seq`` (mod 256)."""
    mask = (1 << BITS) - 1
    word = ((_code(x) & mask) << 40) | ((_code(y) & mask) << 16) | ((seq % 256) << 8)
    return word.to_bytes(FRAME_BYTES, "big")


def decode_position(data: bytes) -> tuple[float, float, int]:
    """(x, y, seq) of a frame, NaN where not available; raises ImuCodecError on a bad length."""
    if len(data) != FRAME_BYTES:
        raise ImuCodecError(f"a position frame has 8 bytes, got {len(data)}")
    word = int.from_bytes(data, "big")
    values = []
    for shift in (40, 16):
        code = (word >> shift) & ((1 << BITS) - 1)
        code = code - (1 << BITS) if code >= 1 << (BITS - 1) else code
        values.append(math.nan if code == NA else code * LSB)
    return values[0], values[1], (word >> 8) & 0xFF
