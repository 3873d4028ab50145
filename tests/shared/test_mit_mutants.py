"""MIT codec behaviour that mutation testing (mutmut 3, benchmarks/mutation.py) found untested.

Each test here was written to kill mutants of ``shared/mit.py`` that survived the other tests:
mostly code that those tests only ran at import time (module-level ``MitRanges.from_model``,
``ActuatorCodec.for_model``), where mutmut never activates a mutant, and a few contracts no
test stated (error messages naming the frame kind or field, float64 tables, number types other
than float, warning-free refusal).  Mutants argued equivalent are listed, with the reason, in
``benchmarks/mutation_equivalent_mit.toml``.
"""

from __future__ import annotations

import warnings
from decimal import Decimal

import numpy as np
import pytest

from shared.errors import MitCodecError
from shared.mit import (
    ActuatorCodec,
    CommandEncoder,
    MitRanges,
    decode_commands,
    decode_replies,
    encode_commands,
    encode_replies,
    float_to_uint,
    uint_to_float,
)
from shared.robot import ActuatorModel, load_robot

FIELDS = ("p", "v", "kp", "kd", "t", "i")
COMMAND_FIELDS = ("p", "v", "kp", "kd", "t")
# The protocol's field widths, from the module docstring: p 16 | v 12 | kp 12 | kd 12 | t 12 and
# the reply's p 16 | v 12 | i 12.
WIDTHS = {"p": 16, "v": 12, "kp": 12, "kd": 12, "t": 12, "i": 12}


def distinct_model() -> ActuatorModel:
    """An actuator whose twelve range ends all differ, so that a field read from the wrong
    attribute (or not at all) cannot go unnoticed."""
    base = load_robot("eels").actuator_of(0).model_dump()
    ends = {
        "p": (-3.25, 4.5),
        "v": (-7.0, 8.75),
        "kp": (1.5, 11.0),
        "kd": (0.25, 13.0),
        "t": (-17.0, 18.5),
        "i": (-19.0, 21.25),
    }
    for name, (low, high) in ends.items():
        base[f"{name}_min"], base[f"{name}_max"] = low, high
    return ActuatorModel(**base)


def integer_ranges() -> MitRanges:
    """Ranges given as integer arrays, as a JSON or TOML reader gives whole-number limits."""
    ends = {
        "p": (-12, 12),
        "v": (-65, 65),
        "kp": (0, 500),
        "kd": (0, 5),
        "t": (-18, 18),
        "i": (-40, 40),
    }
    return MitRanges(**{k: (np.asarray(lo), np.asarray(hi)) for k, (lo, hi) in ends.items()})


# --- Ranges of one actuator model ------------------------------------------------------------


def test_ranges_from_a_model_are_its_limits_as_float64_scalars() -> None:
    model = distinct_model()
    ranges = MitRanges.from_model(model)
    for name in FIELDS:
        low, high = ranges.field(name)
        assert (low.dtype, high.dtype) == (np.float64, np.float64), name
        assert (low.shape, high.shape) == ((), ()), name
        assert float(low) == getattr(model, f"{name}_min"), name
        assert float(high) == getattr(model, f"{name}_max"), name


def test_ranges_from_a_model_decode_the_extreme_codes_to_its_limits() -> None:
    model = distinct_model()
    ranges = MitRanges.from_model(model)
    low = decode_commands(bytes(8), ranges)
    high = decode_commands(b"\xff" * 8, ranges)
    for name in COMMAND_FIELDS:
        assert float(getattr(low, name)[0]) == getattr(model, f"{name}_min"), name
        assert float(getattr(high, name)[0]) == getattr(model, f"{name}_max"), name
    reply = decode_replies(b"\x05" + b"\xff" * 5, ranges)
    assert float(reply.i[0]) == model.i_max


def test_scalar_codec_for_a_model_holds_its_limits_as_floats() -> None:
    model = distinct_model()
    codec = ActuatorCodec.for_model(model)
    for name in FIELDS:
        low, high = getattr(codec, name)
        assert (type(low), type(high)) == (float, float), name
        assert (low, high) == (getattr(model, f"{name}_min"), getattr(model, f"{name}_max"))


def test_scalar_codec_for_a_model_agrees_with_the_vectorized_ranges() -> None:
    model = distinct_model()
    codec = ActuatorCodec.for_model(model)
    ranges = MitRanges.from_model(model)
    frame = codec.encode_reply(9, 1.0, -2.0, 3.0)
    assert frame == encode_replies(9, 1.0, -2.0, 3.0, ranges)[0].tobytes()
    command = bytes([0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC, 0xDE, 0xF0])
    vectorized = decode_commands(command, ranges)
    want = tuple(float(getattr(vectorized, name)[0]) for name in COMMAND_FIELDS)
    assert codec.decode_command(command) == want


# --- Encoder tables and quantisation step ----------------------------------------------------


def test_command_tables_are_float64_rows_in_field_order_even_for_integer_ranges() -> None:
    ranges = integer_ranges()
    low, high, steps, span = ranges.command_tables(3)
    for table in (low, high, steps, span):
        assert table.shape == (len(COMMAND_FIELDS), 3)
        assert table.dtype == np.float64
    for row, name in enumerate(COMMAND_FIELDS):
        field_low, field_high = (float(x) for x in ranges.field(name))
        assert low[row].tolist() == [field_low] * 3, name
        assert high[row].tolist() == [field_high] * 3, name
        assert steps[row].tolist() == [2.0 ** WIDTHS[name] - 1] * 3, name
        assert span[row].tolist() == [field_high - field_low] * 3, name


def test_integer_ranges_encode_like_their_float_values() -> None:
    ints = integer_ranges()
    floats = MitRanges(
        **{
            name: tuple(np.asarray(end, dtype=np.float64) for end in ints.field(name))
            for name in FIELDS
        }
    )
    fields = (1.3, -20.0, 123.4, 2.2, -7.7)
    assert encode_commands(*fields, ints).tobytes() == encode_commands(*fields, floats).tobytes()


@pytest.mark.parametrize("name", FIELDS)
def test_lsb_is_the_span_over_the_top_code(name: str) -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    low, high = (float(x) for x in ranges.field(name))
    assert float(ranges.lsb(name)) == pytest.approx(
        (high - low) / (2 ** WIDTHS[name] - 1), rel=1e-12
    )


def test_lsb_is_the_step_between_adjacent_decoded_codes() -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    # p code 0x1234 then 0x1235; t code 0x0AB then 0x0AC.
    command = decode_commands(
        [[0x12, 0x34, 0, 0, 0, 0, 0x00, 0xAB], [0x12, 0x35, 0, 0, 0, 0, 0x00, 0xAC]], ranges
    )
    assert float(np.diff(command.p)[0]) == pytest.approx(float(ranges.lsb("p")), rel=1e-9)
    assert float(np.diff(command.t)[0]) == pytest.approx(float(ranges.lsb("t")), rel=1e-9)
    # i code 0x123 then 0x124.
    reply = decode_replies([[1, 0, 0, 0, 0x01, 0x23], [1, 0, 0, 0, 0x01, 0x24]], ranges)
    assert float(np.diff(reply.i)[0]) == pytest.approx(float(ranges.lsb("i")), rel=1e-9)


def test_lsb_is_float64_whatever_dtype_the_ranges_come_in() -> None:
    single = MitRanges(
        **{
            name: tuple(np.asarray(end, dtype=np.float32) for end in integer_ranges().field(name))
            for name in FIELDS
        }
    )
    for name in FIELDS:
        assert single.lsb(name).dtype == np.float64, name


# --- Number types other than float -----------------------------------------------------------


@pytest.mark.parametrize("as_decimal", ["value", "low", "high"])
def test_float_to_uint_takes_decimals_like_their_float_values(as_decimal: str) -> None:
    # A limit read with json.load(parse_float=Decimal) or tomllib.load(parse_float=Decimal).
    for value in (-20.0, -12.5, -1.25, 0.0, 3.3, 12.5, 99.0):
        args = {"value": value, "low": -12.5, "high": 12.5}
        want = float_to_uint(args["value"], args["low"], args["high"], 16, "p")
        args[as_decimal] = Decimal(str(args[as_decimal]))
        got = float_to_uint(args["value"], args["low"], args["high"], 16, "p")
        assert got.dtype == np.int64
        assert int(got) == int(want), value


def test_float_to_uint_saturates_integers_too_wide_for_int64() -> None:
    # Saturated, never wrapped: not even an integer beyond 64 bits may wrap round.
    assert int(float_to_uint(10**30, -12.5, 12.5, 16, "p")) == 2**16 - 1
    assert int(float_to_uint(-(10**30), -12.5, 12.5, 16, "p")) == 0


@pytest.mark.parametrize("as_decimal", ["low", "high"])
def test_uint_to_float_takes_decimal_range_ends(as_decimal: str) -> None:
    ends = {"low": -65.0, "high": 65.0}
    codes = np.arange(0, 4096, 117)
    want = uint_to_float(codes, ends["low"], ends["high"], 12)
    ends[as_decimal] = Decimal(str(ends[as_decimal]))
    got = uint_to_float(codes, ends["low"], ends["high"], 12)
    assert got.dtype == np.float64
    assert got.tolist() == want.tolist()


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int32, np.float32, np.longdouble])
def test_uint_to_float_gives_float64_whatever_dtype_the_codes_come_in(dtype: type) -> None:
    codes = np.arange(0, 256, 5)
    want = uint_to_float(codes, -12.5, 12.5, 16)
    got = uint_to_float(codes.astype(dtype), -12.5, 12.5, 16)
    assert got.dtype == np.float64
    assert got.tolist() == want.tolist()


# --- Refusal of bad input --------------------------------------------------------------------


def test_complex_command_fields_are_refused_not_cut_to_their_real_part() -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    for index in range(len(COMMAND_FIELDS)):
        fields: list[complex | float] = [0.0] * len(COMMAND_FIELDS)
        fields[index] = 1.0 + 2.0j
        with pytest.raises((TypeError, ValueError)):
            encode_commands(*fields, ranges)


def test_complex_reply_values_and_ids_are_refused() -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    with pytest.raises((TypeError, ValueError)):
        encode_replies(1, 1.0 + 2.0j, 0.0, 0.0, ranges)
    with pytest.raises((TypeError, ValueError)):
        encode_replies(1, 0.0, 0.0, 3.0j, ranges)
    with pytest.raises((TypeError, ValueError)):
        encode_replies(7 + 1j, 0.0, 0.0, 0.0, ranges)


@pytest.mark.parametrize("field", COMMAND_FIELDS)
def test_non_finite_commands_raise_one_clean_error_and_no_warnings(field: str) -> None:
    # The robot's loop must see the MitCodecError, not a RuntimeWarning from quantising the
    # fields checked before the bad one.
    ranges = MitRanges.for_robot(load_robot("eels"))
    values = {name: np.full(20, 0.5) for name in COMMAND_FIELDS}
    values[field][7] = np.nan
    encoder = CommandEncoder(ranges, 20)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(MitCodecError, match=rf"^{field}: joint 7 is nan, not a finite number$"):
            encoder.encode(*(values[name] for name in COMMAND_FIELDS))
        with pytest.raises(MitCodecError, match=rf"^{field}: joint 7 is nan"):
            encode_commands(*(values[name] for name in COMMAND_FIELDS), ranges)


def test_wrong_length_frames_are_refused_naming_the_frame_kind() -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    with pytest.raises(
        MitCodecError, match=r"^command frames must be 8 bytes, got shape \(1, 7\)$"
    ):
        decode_commands(bytes(7), ranges)
    with pytest.raises(
        MitCodecError, match=r"^command frames must be 8 bytes, got shape \(2, 6\)$"
    ):
        decode_commands(np.zeros((2, 6), dtype=np.uint8), ranges)
    with pytest.raises(MitCodecError, match=r"^reply frames must be 6 bytes, got shape \(1, 8\)$"):
        decode_replies(bytes(8), ranges)
    with pytest.raises(MitCodecError, match=r"^reply frames must be 6 bytes, got shape \(3, 5\)$"):
        decode_replies(np.zeros((3, 5), dtype=np.uint8), ranges)


@pytest.mark.parametrize("field", ["p", "v", "i"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_scalar_reply_encoder_names_the_non_finite_field(field: str, bad: float) -> None:
    codec = ActuatorCodec.for_model(load_robot("eels").actuator_of(0))
    values = {"p": 0.0, "v": 0.0, "i": 0.0, field: bad}
    with pytest.raises(MitCodecError, match=rf"^{field}: {bad} is not a finite number$"):
        codec.encode_reply(3, values["p"], values["v"], values["i"])


# --- Joint count of a batch ------------------------------------------------------------------


def test_scalar_fields_give_one_frame_per_joint_of_per_joint_position_minima() -> None:
    # Ranges broadcast against the joints: a per-joint p minimum with one shared maximum.
    model = load_robot("eels").actuator_of(0)
    shared = MitRanges.from_model(model)
    minima = np.array([-12.5, -6.0, -1.0])
    ranges = MitRanges(
        p=(minima, np.asarray(model.p_max)),
        v=shared.v,
        kp=shared.kp,
        kd=shared.kd,
        t=shared.t,
        i=shared.i,
    )
    frames = encode_commands(model.p_max, 0.0, 0.0, 0.0, 0.0, ranges)
    assert frames.shape == (3, 8)
    assert frames.dtype == np.uint8
    decoded = decode_commands(frames, ranges)
    assert decoded.p.tolist() == [model.p_max] * 3
    low = decode_commands(encode_commands(-20.0, 0.0, 0.0, 0.0, 0.0, ranges), ranges)
    assert low.p.tolist() == minima.tolist()
