"""The IMU's frames on the bus: encode and decode, no I/O (in ``shared/sensors.dbc``).

The robot description's ``[imu]`` names the link it is fixed to and the CAN ID of its first
frame.  Each sample is two standard 8-byte frames, big-endian bit fields, sent back to back:

Orientation (ID ``can_id``): the link's attitude in the world as a quaternion, w, x, y, z::

    q_w 15 | q_x 15 | q_y 15 | q_z 15 | seq 4

Angular rate (ID ``can_id + 1``): the link's angular velocity in its own axes, rad/s::

    w_x 16 | w_y 16 | w_z 16 | seq 8 | reserved 8

Quaternion components are signed (two's complement) codes of ``1/16383``: ±1 is ±16383.  Each
component saturates at ±1, but a quaternion's norm is not forced: a sensor that sends a non-unit
one (half of a unit quaternion, or all four at 1) is seen by the receiver to be sending
garbage.  Rates
are signed codes of 0.001 rad/s (±32.767 rad/s).  The most negative code of every signed field
(−16384, −32768) means **not available** and decodes to NaN, as a sensor reports a failed
measurement (the automotive convention), so NaN has a wire form.  ``seq`` counts samples (the
orientation frame carries its low 4 bits): a receiver pairs the frames by it and rejects a
sample whose counter does not move.  Values are rounded to the nearest code and saturated to
the range; NaN encodes to not-available.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.errors import ImuCodecError

FloatArray = npt.NDArray[np.float64]

FRAME_BYTES = 8
QUATERNION_BITS = 15
QUATERNION_SCALE = 2 ** (QUATERNION_BITS - 1) - 1  # code of 1.0: 16383
QUATERNION_NA = -(2 ** (QUATERNION_BITS - 1))  # -16384, "not available"
RATE_BITS = 16
RATE_LSB = 0.001  # rad/s per code
RATE_NA = -(2 ** (RATE_BITS - 1))  # -32768
SEQ_BITS_ORIENTATION = 4
SEQ_MODULUS = 256  # the rate frame's 8-bit counter
_RATE_FRAME = struct.Struct(">hhhB")  # the rate frame's three codes and its counter


@dataclass(frozen=True)
class ImuSample:
    """One decoded sample: ``quaternion`` (4,) w, x, y, z (NaN where not available),
    ``angular_rate`` (3,) rad/s in the link's axes (NaN where not available), ``seq``."""

    quaternion: FloatArray
    angular_rate: FloatArray
    seq: int


def _signed_code(value: float, scale: float, bits: int) -> int:
    """Nearest signed code of ``value·scale``, saturated to the valid codes; NaN → not-available."""
    na: int = -(1 << (bits - 1))
    if math.isnan(value):
        return na
    top: int = (1 << (bits - 1)) - 1
    return int(max(-top, min(top, math.floor(value * scale + 0.5))))


def _from_code(code: int, bits: int) -> int:
    """Two's complement ``bits``-wide field to a signed int."""
    return code - (1 << bits) if code >= 1 << (bits - 1) else code


def encode_orientation(quaternion: FloatArray, seq: int) -> bytes:
    """The orientation frame of ``quaternion`` (w, x, y, z) and sample counter ``seq``."""
    q = np.asarray(quaternion, dtype=np.float64)
    if q.shape != (4,):
        raise ImuCodecError(f"a quaternion has 4 components, got shape {q.shape}")
    word = 0
    mask = (1 << QUATERNION_BITS) - 1
    for component in q:
        code = _signed_code(float(component), QUATERNION_SCALE, QUATERNION_BITS)
        word = (word << QUATERNION_BITS) | (code & mask)
    word = (word << SEQ_BITS_ORIENTATION) | (seq % (1 << SEQ_BITS_ORIENTATION))
    return word.to_bytes(FRAME_BYTES, "big")


def encode_rate(angular_rate: FloatArray, seq: int) -> bytes:
    """The angular-rate frame of ``angular_rate`` (3,) rad/s and sample counter ``seq``."""
    w = np.asarray(angular_rate, dtype=np.float64)
    if w.shape != (3,):
        raise ImuCodecError(f"an angular rate has 3 components, got shape {w.shape}")
    codes = [_signed_code(float(c), 1.0 / RATE_LSB, RATE_BITS) & 0xFFFF for c in w]
    return b"".join(c.to_bytes(2, "big") for c in codes) + bytes([seq % SEQ_MODULUS, 0])


def orientation_values(data: bytes) -> tuple[float, float, float, float, int]:
    """(w, x, y, z, 4-bit seq) of an orientation frame as plain floats (NaN where not
    available): :func:`decode_orientation` without arrays, for a receiver's every cycle."""
    if len(data) != FRAME_BYTES:
        raise ImuCodecError(f"an IMU orientation frame has 8 bytes, got {len(data)}")
    word = int.from_bytes(data, "big")
    mask, sign, scale = (1 << QUATERNION_BITS) - 1, 1 << (QUATERNION_BITS - 1), QUATERNION_SCALE
    out = []
    for shift in (49, 34, 19, 4):
        code = (word >> shift) & mask
        code = code - (1 << QUATERNION_BITS) if code >= sign else code
        out.append(math.nan if code == QUATERNION_NA else code / scale)
    return out[0], out[1], out[2], out[3], word & 0xF


def decode_orientation(data: bytes) -> tuple[FloatArray, int]:
    """(quaternion (4,) with NaN for not-available components, 4-bit seq) of a frame."""
    w, x, y, z, seq = orientation_values(data)
    return np.array([w, x, y, z]), seq


def rate_values(data: bytes) -> tuple[float, float, float, int]:
    """(w_x, w_y, w_z rad/s, 8-bit seq) of a rate frame as plain floats (NaN where not
    available): :func:`decode_rate` without arrays."""
    if len(data) != FRAME_BYTES:
        raise ImuCodecError(f"an IMU rate frame has 8 bytes, got {len(data)}")
    codes = _RATE_FRAME.unpack_from(data)
    a, b, c = (math.nan if code == RATE_NA else code * RATE_LSB for code in codes[:3])
    return a, b, c, codes[3]


def decode_rate(data: bytes) -> tuple[FloatArray, int]:
    """(angular rate (3,) rad/s with NaN for not-available components, 8-bit seq) of a frame."""
    a, b, c, seq = rate_values(data)
    return np.array([a, b, c]), seq
