"""The MIT mini-cheetah actuator CAN protocol: pure, vectorized encode/decode, no I/O.

Command (host → actuator, standard ID = actuator ID, 8 bytes, big-endian bit fields)::

    p_des 16 | v_des 12 | kp 12 | kd 12 | t_ff 12

Reply (actuator → host ID, 6 bytes)::

    id 8 | p 16 | v 12 | i 12

Each field maps its range linearly onto an unsigned integer:
``u = floor((x - min) * (2^bits - 1) / (max - min) + 1/2)``.  Values are saturated to the range
before quantising (never wrapped: a wrapped torque reverses the joint), and NaN/inf is refused with
:class:`~shared.errors.MitCodecError` naming the field and the joint index.  Rounding to nearest
keeps ``decode(encode(x))`` within half an LSB; the mini-cheetah firmware truncates, which is
within one LSB of ours.

Special frames: ``FF×7`` then ``FC`` (enter motor mode), ``FD`` (exit), ``FE`` (set zero).  A
command whose fields saturate to exactly those bytes (every field at its maximum, t_ff in its top
3 LSB) would be taken by the firmware as a mode change, so the encoder lowers t_ff to the next code
below (``0xFFB``, at most 3 LSB less torque) instead.

Arrays are ``(joint,)`` per field and ``(joint, 8)`` / ``(joint, 6)`` ``uint8`` per frame; ranges
broadcast against the joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.errors import MitCodecError
from shared.robot import ActuatorModel, RobotDescription

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Bytes2D = npt.NDArray[np.uint8]
ArrayLike = float | npt.ArrayLike

COMMAND_BITS = {"p": 16, "v": 12, "kp": 12, "kd": 12, "t": 12}
REPLY_BITS = {"p": 16, "v": 12, "i": 12}
COMMAND_BYTES = 8
REPLY_BYTES = 6

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES: dict[bytes, Literal["enter", "exit", "zero"]] = {
    ENTER_MOTOR_MODE: "enter",
    EXIT_MOTOR_MODE: "exit",
    SET_ZERO: "zero",
}
_SAFE_T_CODE = 0xFFB  # the highest t_ff code that cannot complete a special frame


@dataclass(frozen=True)
class MitRanges:
    """Field ranges of one actuator model or, as (joint,) arrays, of every joint of a robot."""

    p: tuple[FloatArray, FloatArray]  # rad
    v: tuple[FloatArray, FloatArray]  # rad/s
    kp: tuple[FloatArray, FloatArray]  # N·m/rad
    kd: tuple[FloatArray, FloatArray]  # N·m·s/rad
    t: tuple[FloatArray, FloatArray]  # N·m
    i: tuple[FloatArray, FloatArray]  # A

    def __post_init__(self) -> None:
        for name in ("p", "v", "kp", "kd", "t", "i"):
            low, high = (np.asarray(end, dtype=np.float64) for end in getattr(self, name))
            if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
                raise MitCodecError(f"{name} range holds NaN or inf")
            if not np.all(low < high):
                raise MitCodecError(f"{name} range: min must be below max, got {low} .. {high}")

    @classmethod
    def from_model(cls, model: ActuatorModel) -> MitRanges:
        def pair(name: str) -> tuple[FloatArray, FloatArray]:
            return (
                np.asarray(getattr(model, f"{name}_min"), dtype=np.float64),
                np.asarray(getattr(model, f"{name}_max"), dtype=np.float64),
            )

        return cls(p=pair("p"), v=pair("v"), kp=pair("kp"), kd=pair("kd"), t=pair("t"), i=pair("i"))

    @classmethod
    def for_robot(cls, robot: RobotDescription) -> MitRanges:
        """Per-joint ranges in the robot's joint order."""
        models = [robot.actuator_of(index) for index in range(robot.n_joints)]

        def pair(name: str) -> tuple[FloatArray, FloatArray]:
            return (
                np.array([getattr(m, f"{name}_min") for m in models], dtype=np.float64),
                np.array([getattr(m, f"{name}_max") for m in models], dtype=np.float64),
            )

        return cls(p=pair("p"), v=pair("v"), kp=pair("kp"), kd=pair("kd"), t=pair("t"), i=pair("i"))

    def field(self, name: str) -> tuple[FloatArray, FloatArray]:
        """(min, max) of a field by name: ``p``, ``v``, ``kp``, ``kd``, ``t`` or ``i``."""
        pair: tuple[FloatArray, FloatArray] = getattr(self, name)
        return pair

    def command_tables(self, joints: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(min, max, 2^bits − 1, span) of the five command fields, ``(5, joints)`` each.

        Built once per joint count and kept on the (frozen) instance: the encoder's hot path.
        """
        cache: dict[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = (
            self.__dict__.setdefault("_tables", {})
        )
        if joints not in cache:
            pairs = [self.field(name) for name in COMMAND_BITS]
            low = np.array([np.broadcast_to(lo, (joints,)) for lo, _ in pairs], dtype=np.float64)
            high = np.array([np.broadcast_to(hi, (joints,)) for _, hi in pairs], dtype=np.float64)
            steps = np.array([[2**bits - 1] for bits in COMMAND_BITS.values()], dtype=np.float64)
            cache[joints] = (low, high, np.broadcast_to(steps, low.shape).copy(), high - low)
        return cache[joints]

    def lsb(self, field: str) -> FloatArray:
        """One quantisation step of a field, in its unit."""
        low, high = self.field(field)
        bits = COMMAND_BITS.get(field) or REPLY_BITS[field]
        return np.asarray((high - low) / (2**bits - 1), dtype=np.float64)


def float_to_uint(x: ArrayLike, low: ArrayLike, high: ArrayLike, bits: int, field: str) -> IntArray:
    """Saturate to [low, high] and quantise to ``bits``; raises MitCodecError on NaN/inf."""
    values = np.asarray(x, dtype=np.float64)
    bad = ~np.isfinite(values)
    if np.any(bad):
        index = int(np.flatnonzero(bad.ravel())[0])
        raise MitCodecError(
            f"{field}: joint {index} is {values.ravel()[index]}, not a finite number"
        )
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    clipped = np.clip(values, lo, hi)
    codes = np.floor((clipped - lo) * (2**bits - 1) / (hi - lo) + 0.5)
    result: IntArray = np.clip(codes, 0, 2**bits - 1).astype(np.int64)
    return result


def uint_to_float(u: npt.ArrayLike, low: ArrayLike, high: ArrayLike, bits: int) -> FloatArray:
    """The value a code stands for."""
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    return np.asarray(np.asarray(u, dtype=np.float64) * (hi - lo) / (2**bits - 1) + lo)


def carried(ranges: MitRanges, field: str, values: ArrayLike) -> FloatArray:
    """What a command field's ``values`` (joint,) arrive as at the firmware: saturated to the
    field's range, quantised to its bits and decoded."""
    low, high = ranges.field(field)
    bits = COMMAND_BITS[field]
    return uint_to_float(float_to_uint(values, low, high, bits, field), low, high, bits)


def still_torque(ranges: MitRanges, kd: ArrayLike) -> FloatArray:
    """The feed-forward torque (N·m, per joint) to send with v_des = 0 so that the firmware adds
    as near nothing as the codes allow.  Neither field has a code for 0 (4,095 steps across a
    symmetric range): v_des = 0 arrives as half a step (+0.0159 rad/s on ±65 rad/s), which the
    law multiplies by kd (0.79 N·m at kd 50), and t_ff = 0 as +0.0488 N·m (on ±200 N·m): a
    0.84 N·m push on every joint that a replay of the position law (v_des = t_ff = 0) does not
    have.  ``-kd·v₀``, kd and v₀ as the frame carries them, nets the two to within half a t_ff
    step (−0.036 N·m on EELS)."""
    kd = np.asarray(kd, dtype=np.float64)
    zero_rate = carried(ranges, "v", np.zeros_like(kd))
    torque: FloatArray = -carried(ranges, "kd", kd) * zero_rate
    return torque


def servo_gains(robot: RobotDescription) -> tuple[FloatArray, FloatArray]:
    """(kp, kd) per joint as the actuators run them: the description's PD gains as the MIT
    command frame carries them (12 bits each; EELS's kp 1000 arrives as 1000.244).  The studio's
    position servos use these, so that a replay runs the law the bus delivers: the demo's 4 s
    EELS formula went 22 % further over the bus than in its replay with the exact gains."""
    ranges = MitRanges.for_robot(robot)
    n = robot.n_joints
    return (
        carried(ranges, "kp", np.full(n, robot.control.kp)),
        carried(ranges, "kd", np.full(n, robot.control.kd)),
    )


@dataclass(frozen=True)
class Command:
    """Decoded command fields, (joint,) each: set-point, gains and feed-forward torque."""

    p: FloatArray
    v: FloatArray
    kp: FloatArray
    kd: FloatArray
    t: FloatArray


@dataclass(frozen=True)
class Reply:
    """Decoded reply fields, (frame,) each: actuator id, position, velocity, current."""

    actuator_id: IntArray
    p: FloatArray
    v: FloatArray
    i: FloatArray


def encode_commands(
    p: ArrayLike, v: ArrayLike, kp: ArrayLike, kd: ArrayLike, t: ArrayLike, ranges: MitRanges
) -> Bytes2D:
    """Command frames for every joint, ``(joint, 8)`` uint8 (fields broadcast together).

    Raises MitCodecError, naming the field and joint, on NaN/inf.  The robot's loop uses a
    :class:`CommandEncoder` instead, which gives the same bytes without allocating.
    """
    fields = np.array(
        np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(f, dtype=np.float64)) for f in (p, v, kp, kd, t))
        ),
        dtype=np.float64,
    )
    joints = np.broadcast_shapes(fields.shape[1:], np.shape(ranges.p[0]))[0]
    encoder = CommandEncoder(ranges, joints)
    encoder.fields[:] = fields
    return encoder.pack().copy()


_FIELD_SHIFTS = np.array([[48], [36], [24], [12], [0]], dtype=np.uint64)
_SPECIAL_PREFIX = np.uint64(0xFFFFFFFFFFFFF)  # word >> 12 of FF×7 then FC/FD/FE: 52 one bits


class CommandEncoder:
    """:func:`encode_commands` for a fixed number of joints, into buffers allocated once.

    All five fields are quantised in one pass and packed as one big-endian 64-bit word per
    joint.  :meth:`encode` returns a view of the encoder's own frame buffer, overwritten by the
    next call: copy what must outlive it.  One encoder per thread.
    """

    def __init__(self, ranges: MitRanges, joints: int) -> None:
        self.low, self.high, self.steps, self.span = ranges.command_tables(joints)
        self.fields = np.zeros((len(COMMAND_BITS), joints), dtype=np.float64)
        self._codes = np.zeros_like(self.fields, dtype=np.uint64)
        self._word = np.zeros(joints, dtype=np.uint64)
        self._probe = np.zeros(joints, dtype=np.uint64)
        self._special = np.zeros(joints, dtype=bool)
        self._big_endian = np.zeros(joints, dtype=">u8")
        self.frames: Bytes2D = self._big_endian.view(np.uint8).reshape(joints, COMMAND_BYTES)

    def encode(
        self, p: ArrayLike, v: ArrayLike, kp: ArrayLike, kd: ArrayLike, t: ArrayLike
    ) -> Bytes2D:
        """Frames ``(joint, 8)`` for set-point (rad), velocity (rad/s), gains (N·m/rad,
        N·m·s/rad) and feed-forward torque (N·m), each a scalar or ``(joint,)``.  Raises
        MitCodecError on NaN/inf, ValueError on a wrong shape."""
        fields = self.fields
        fields[0], fields[1], fields[2], fields[3], fields[4] = p, v, kp, kd, t
        return self.pack()

    def pack(self) -> Bytes2D:
        """Quantise and pack :attr:`fields` (overwritten) into :attr:`frames`."""
        f = self.fields
        if not np.isfinite(f).all():
            for name, row in zip(COMMAND_BITS, f, strict=True):
                float_to_uint(row, 0.0, 1.0, 1, name)  # raises, naming the field and joint
        # Same operation order as float_to_uint, so that both round identically.
        np.maximum(f, self.low, out=f)
        np.minimum(f, self.high, out=f)
        np.subtract(f, self.low, out=f)
        np.multiply(f, self.steps, out=f)
        np.divide(f, self.span, out=f)
        np.add(f, 0.5, out=f)
        np.floor(f, out=f)
        codes, word = self._codes, self._word
        np.copyto(codes, f, casting="unsafe")
        np.left_shift(codes, _FIELD_SHIFTS, out=codes)
        np.bitwise_or.reduce(codes, axis=0, out=word)
        # Every field at its maximum with t_ff in its top 3 codes would read as FC/FD/FE.
        np.right_shift(word, np.uint64(12), out=self._probe)
        np.equal(self._probe, _SPECIAL_PREFIX, out=self._special)
        if self._special.any():
            t_code = word & np.uint64(0xFFF)
            collides = self._special & (t_code >= 0xFFC) & (t_code <= 0xFFE)
            safe = (word & ~np.uint64(0xFFF)) | np.uint64(_SAFE_T_CODE)
            np.copyto(word, safe, where=collides)
        self._big_endian[:] = word
        return self.frames


def _as_frames(frames: npt.ArrayLike | bytes, width: int, what: str) -> IntArray:
    if isinstance(frames, bytes | bytearray):
        frames = np.frombuffer(bytes(frames), dtype=np.uint8)
    array = np.atleast_2d(np.asarray(frames))
    if array.ndim != 2 or array.shape[1] != width:
        raise MitCodecError(f"{what} frames must be {width} bytes, got shape {array.shape}")
    return array.astype(np.int64)


def decode_commands(frames: npt.ArrayLike | bytes, ranges: MitRanges) -> Command:
    """Fields of ``(joint, 8)`` command frames (special frames are not commands: check first)."""
    b = _as_frames(frames, COMMAND_BYTES, "command")
    codes = {
        "p": (b[:, 0] << 8) | b[:, 1],
        "v": (b[:, 2] << 4) | (b[:, 3] >> 4),
        "kp": ((b[:, 3] & 0xF) << 8) | b[:, 4],
        "kd": (b[:, 5] << 4) | (b[:, 6] >> 4),
        "t": ((b[:, 6] & 0xF) << 8) | b[:, 7],
    }
    values = {
        name: uint_to_float(code, *ranges.field(name), COMMAND_BITS[name])
        for name, code in codes.items()
    }
    return Command(**values)


def _actuator_ids(actuator_id: npt.ArrayLike) -> IntArray:
    """Whole numbers 0..255 (a float with no fraction counts), as int64; anything else (a
    fraction, NaN, a complex number, an int too large for int64) is refused, never cut."""
    raw = np.atleast_1d(np.asarray(actuator_id))
    if raw.dtype.kind in "iu":
        valid = (raw >= 0) & (raw <= 0xFF)
    elif raw.dtype.kind == "f":
        valid = np.isfinite(raw) & (raw == np.round(raw)) & (raw >= 0) & (raw <= 0xFF)
    else:
        valid = np.zeros(raw.shape, dtype=bool)
    if not np.all(valid):
        raise MitCodecError(f"actuator_id: {raw.tolist()} must be whole numbers 0..255 (one byte)")
    ids: IntArray = raw.astype(np.int64)
    return ids


def encode_replies(
    actuator_id: npt.ArrayLike, p: ArrayLike, v: ArrayLike, i: ArrayLike, ranges: MitRanges
) -> Bytes2D:
    """Reply frames, ``(joint, 6)`` uint8: what the actuator firmware sends."""
    ids = _actuator_ids(actuator_id)
    ids, *fields = np.broadcast_arrays(
        ids, *(np.atleast_1d(np.asarray(f, dtype=np.float64)) for f in (p, v, i))
    )
    ids, cp, cv, ci = np.broadcast_arrays(
        ids,
        *(
            float_to_uint(value, *ranges.field(name), REPLY_BITS[name], name)
            for name, value in zip(REPLY_BITS, fields, strict=True)
        ),
    )
    frames = np.empty((ids.shape[0], REPLY_BYTES), dtype=np.uint8)
    frames[:, 0] = ids
    frames[:, 1] = cp >> 8
    frames[:, 2] = cp & 0xFF
    frames[:, 3] = cv >> 4
    frames[:, 4] = ((cv & 0xF) << 4) | (ci >> 8)
    frames[:, 5] = ci & 0xFF
    return frames


def decode_replies(frames: npt.ArrayLike | bytes, ranges: MitRanges) -> Reply:
    """Fields of ``(frame, 6)`` reply frames; byte 0 names the actuator (demultiplex on it)."""
    b = _as_frames(frames, REPLY_BYTES, "reply")
    return Reply(
        actuator_id=b[:, 0],
        p=uint_to_float((b[:, 1] << 8) | b[:, 2], *ranges.p, REPLY_BITS["p"]),
        v=uint_to_float((b[:, 3] << 4) | (b[:, 4] >> 4), *ranges.v, REPLY_BITS["v"]),
        i=uint_to_float(((b[:, 4] & 0xF) << 8) | b[:, 5], *ranges.i, REPLY_BITS["i"]),
    )


@dataclass(frozen=True)
class ActuatorCodec:
    """One actuator's frames, one at a time, in plain Python floats: the firmware's path.

    The same arithmetic, in the same order, as the vectorized functions (IEEE doubles either
    way), so every value and byte equals theirs; for a single frame it skips numpy's per-call
    overhead (~2 µs instead of ~40).
    """

    p: tuple[float, float]
    v: tuple[float, float]
    kp: tuple[float, float]
    kd: tuple[float, float]
    t: tuple[float, float]
    i: tuple[float, float]

    @classmethod
    def for_model(cls, model: ActuatorModel) -> ActuatorCodec:
        def pair(name: str) -> tuple[float, float]:
            return float(getattr(model, f"{name}_min")), float(getattr(model, f"{name}_max"))

        return cls(p=pair("p"), v=pair("v"), kp=pair("kp"), kd=pair("kd"), t=pair("t"), i=pair("i"))

    def decode_command(self, data: bytes) -> tuple[float, float, float, float, float]:
        """(p, v, kp, kd, t_ff) of one 8-byte command frame (check for special frames first).
        Raises MitCodecError on a wrong length."""
        if len(data) != COMMAND_BYTES:
            raise MitCodecError(f"command frames must be {COMMAND_BYTES} bytes, got {len(data)}")
        b0, b1, b2, b3, b4, b5, b6, b7 = data
        return (
            _to_float((b0 << 8) | b1, self.p, 16),
            _to_float((b2 << 4) | (b3 >> 4), self.v, 12),
            _to_float(((b3 & 0xF) << 8) | b4, self.kp, 12),
            _to_float((b5 << 4) | (b6 >> 4), self.kd, 12),
            _to_float(((b6 & 0xF) << 8) | b7, self.t, 12),
        )

    def decode_reply(self, data: bytes) -> tuple[int, float, float, float]:
        """(actuator id, p, v, i) of one 6-byte reply frame; raises MitCodecError on a wrong
        length."""
        if len(data) != REPLY_BYTES:
            raise MitCodecError(f"reply frames must be {REPLY_BYTES} bytes, got {len(data)}")
        b0, b1, b2, b3, b4, b5 = data
        return (
            b0,
            _to_float((b1 << 8) | b2, self.p, 16),
            _to_float((b3 << 4) | (b4 >> 4), self.v, 12),
            _to_float(((b4 & 0xF) << 8) | b5, self.i, 12),
        )

    def encode_reply(self, actuator_id: int, p: float, v: float, i: float) -> bytes:
        """One 6-byte reply frame; raises MitCodecError on NaN/inf or an id beyond a byte."""
        if not 0 <= actuator_id <= 0xFF:
            raise MitCodecError(f"actuator_id: {actuator_id} must fit one byte (0..255)")
        cp = _to_code(p, self.p, 16, "p")
        cv = _to_code(v, self.v, 12, "v")
        ci = _to_code(i, self.i, 12, "i")
        return bytes(
            (actuator_id, cp >> 8, cp & 0xFF, cv >> 4, ((cv & 0xF) << 4) | (ci >> 8), ci & 0xFF)
        )


def _to_float(code: int, limits: tuple[float, float], bits: int) -> float:
    low, high = limits
    return float(code) * (high - low) / ((1 << bits) - 1) + low


def _to_code(x: float, limits: tuple[float, float], bits: int, field: str) -> int:
    if not math.isfinite(x):
        raise MitCodecError(f"{field}: {x} is not a finite number")
    low, high = limits
    top = (1 << bits) - 1
    code = math.floor((min(max(x, low), high) - low) * top / (high - low) + 0.5)
    return min(max(code, 0), top)


def reply_actuator_id(data: bytes) -> int:
    """The actuator a reply comes from (byte 0); raises MitCodecError on a wrong length."""
    if len(data) != REPLY_BYTES:
        raise MitCodecError(f"reply must be {REPLY_BYTES} bytes, got {len(data)}")
    return data[0]


def special_kind(data: bytes) -> Literal["enter", "exit", "zero"] | None:
    """Which special frame ``data`` is, or None for an ordinary command."""
    return SPECIAL_FRAMES.get(bytes(data))
