"""Property tests: decode(encode(x)) is within half an LSB for every in-range value."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("hypothesis")
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.mit import (
    ActuatorCodec,
    MitRanges,
    decode_commands,
    decode_replies,
    encode_commands,
    encode_replies,
    special_kind,
)
from shared.robot import load_robot

RANGES = MitRanges.from_model(load_robot("eels").actuator_of(0))


def within(field: str) -> st.SearchStrategy[float]:
    low, high = (float(x) for x in getattr(RANGES, field))
    return st.floats(low, high, allow_nan=False)


@settings(max_examples=500, deadline=None)
@given(within("p"), within("v"), within("kp"), within("kd"), within("t"))
def test_command_round_trip(p: float, v: float, kp: float, kd: float, t: float) -> None:
    frame = encode_commands(p, v, kp, kd, t, RANGES)
    if special_kind(frame[0].tobytes()) is None and not (
        frame[0, :7].tolist() == [0xFF] * 7 and frame[0, 7] == 0xFB
    ):
        decoded = decode_commands(frame, RANGES)
        for name, value in zip(("p", "v", "kp", "kd", "t"), (p, v, kp, kd, t), strict=True):
            error = abs(float(getattr(decoded, name)[0]) - value)
            assert error <= 0.5 * float(RANGES.lsb(name)) * (1 + 1e-9), name


@settings(max_examples=500, deadline=None)
@given(st.integers(0, 255), within("p"), within("v"), within("i"))
def test_reply_round_trip(actuator_id: int, p: float, v: float, i: float) -> None:
    decoded = decode_replies(encode_replies(actuator_id, p, v, i, RANGES), RANGES)
    assert int(decoded.actuator_id[0]) == actuator_id
    for name, value in (("p", p), ("v", v), ("i", i)):
        error = abs(float(getattr(decoded, name)[0]) - value)
        assert error <= 0.5 * float(RANGES.lsb(name)) * (1 + 1e-9), name


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False), st.floats(-1e300, 1e300))
def test_out_of_range_saturates_to_the_nearest_end(p: float, t: float) -> None:
    decoded = decode_commands(encode_commands(p, 0.0, 0.0, 0.0, t, RANGES), RANGES)
    assert -12.5 <= float(decoded.p[0]) <= 12.5
    if p >= 12.5:
        assert float(decoded.p[0]) == 12.5
    if p <= -12.5:
        assert float(decoded.p[0]) == -12.5
    assert np.sign(float(decoded.t[0])) in (np.sign(t), 1.0)


CODEC = ActuatorCodec.for_model(load_robot("eels").actuator_of(0))
ANY_FLOAT = st.floats(-1e4, 1e4, allow_nan=False)  # beyond every range: saturation too


@settings(max_examples=500, deadline=None)
@given(st.integers(0, 255), ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)
def test_scalar_reply_codec_equals_the_vectorized_one(
    actuator_id: int, p: float, v: float, i: float
) -> None:
    # The firmware's one-frame path must give the same bytes and values, not merely close ones.
    frame = CODEC.encode_reply(actuator_id, p, v, i)
    assert frame == encode_replies(actuator_id, p, v, i, RANGES)[0].tobytes()
    reply = decode_replies(frame, RANGES)
    want = (int(reply.actuator_id[0]), float(reply.p[0]), float(reply.v[0]), float(reply.i[0]))
    assert CODEC.decode_reply(frame) == want


@settings(max_examples=500, deadline=None)
@given(st.binary(min_size=8, max_size=8))
def test_scalar_command_decoder_equals_the_vectorized_one(frame: bytes) -> None:
    command = decode_commands(frame, RANGES)
    want = tuple(float(getattr(command, name)[0]) for name in ("p", "v", "kp", "kd", "t"))
    assert CODEC.decode_command(frame) == want
