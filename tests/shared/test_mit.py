"""MIT codec against the committed golden vectors and hand-checked bytes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from shared.errors import MitCodecError
from shared.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    ActuatorCodec,
    CommandEncoder,
    MitRanges,
    decode_commands,
    decode_replies,
    encode_commands,
    encode_replies,
    reply_actuator_id,
    special_kind,
    still_torque,
)
from shared.robot import load_robot

VECTORS = json.loads((Path(__file__).resolve().parents[2] / "shared/vectors/mit.json").read_text())
COMMAND_FIELDS = ("p", "v", "kp", "kd", "t")


def ranges_named(name: str) -> MitRanges:
    r = VECTORS["ranges"][name]
    return MitRanges(**{k: (np.asarray(lo), np.asarray(hi)) for k, (lo, hi) in r.items()})


def test_vector_file_is_big_enough() -> None:
    assert len(VECTORS["commands"]) + len(VECTORS["replies"]) >= 40
    names = " ".join(c["name"] for c in VECTORS["commands"])
    for word in ("zero", "minimum", "maximum", "LSB", "saturates", "collide"):
        assert word in names


@pytest.mark.parametrize("case", VECTORS["commands"], ids=lambda c: f"{c['ranges']}:{c['name']}")
def test_command_golden(case: dict[str, Any]) -> None:
    ranges = ranges_named(case["ranges"])
    fields = case["fields"]
    frame = encode_commands(*(fields[f] for f in COMMAND_FIELDS), ranges)
    assert frame.shape == (1, 8)
    assert frame.dtype == np.uint8
    assert frame[0].tobytes().hex() == case["hex"]
    decoded = decode_commands(bytes.fromhex(case["hex"]), ranges)
    for name in COMMAND_FIELDS:
        low, high = (float(x) for x in getattr(ranges, name))
        want = min(max(fields[name], low), high)
        tolerance = 0.5 * float(ranges.lsb(name)) + 1e-9
        if "collide" in case["name"] and name == "t":
            tolerance = 3.5 * float(ranges.lsb(name))
        assert float(getattr(decoded, name)[0]) == pytest.approx(want, abs=tolerance), name


def test_preallocated_encoder_gives_the_golden_bytes() -> None:
    # Every golden command of one range set in one batch, then again: the same bytes each time,
    # written into the same buffer (the robot's loop allocates nothing here).
    for name in VECTORS["ranges"]:
        cases = [c for c in VECTORS["commands"] if c["ranges"] == name]
        encoder = CommandEncoder(ranges_named(name), len(cases))
        fields = [np.array([c["fields"][f] for c in cases]) for f in COMMAND_FIELDS]
        first = encoder.encode(*fields)
        assert [row.tobytes().hex() for row in first] == [c["hex"] for c in cases]
        encoder.encode(*(np.zeros(len(cases)) for _ in COMMAND_FIELDS))
        again = encoder.encode(*fields)
        assert again is first  # one buffer, overwritten
        assert [row.tobytes().hex() for row in again] == [c["hex"] for c in cases]


def test_preallocated_encoder_refuses_nan_and_wrong_shapes() -> None:
    encoder = CommandEncoder(MitRanges.for_robot(load_robot("eels")), 20)
    velocity = np.zeros(20)
    velocity[7] = np.nan
    with pytest.raises(MitCodecError, match="v: joint 7"):
        encoder.encode(0.0, velocity, 10.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="broadcast"):
        encoder.encode(np.zeros(19), 0.0, 10.0, 1.0, 0.0)


@pytest.mark.parametrize("case", VECTORS["replies"], ids=lambda c: f"{c['ranges']}:{c['name']}")
def test_reply_golden(case: dict[str, Any]) -> None:
    ranges = ranges_named(case["ranges"])
    fields = case["fields"]
    frame = encode_replies(case["actuator_id"], fields["p"], fields["v"], fields["i"], ranges)
    assert frame[0].tobytes().hex() == case["hex"]
    data = bytes.fromhex(case["hex"])
    assert reply_actuator_id(data) == case["actuator_id"]
    decoded = decode_replies(data, ranges)
    assert int(decoded.actuator_id[0]) == case["actuator_id"]
    for name in ("p", "v", "i"):
        low, high = (float(x) for x in getattr(ranges, name))
        want = min(max(fields[name], low), high)
        assert float(getattr(decoded, name)[0]) == pytest.approx(
            want, abs=0.5 * float(ranges.lsb(name)) + 1e-9
        )


def test_actuator_codec_against_the_golden_vectors() -> None:
    for case in VECTORS["replies"]:
        codec = _scalar_codec(case["ranges"])
        fields = case["fields"]
        frame = codec.encode_reply(case["actuator_id"], fields["p"], fields["v"], fields["i"])
        assert frame.hex() == case["hex"], case["name"]
        assert codec.decode_reply(frame)[0] == case["actuator_id"]
    for case in VECTORS["commands"]:
        decoded = decode_commands(bytes.fromhex(case["hex"]), ranges_named(case["ranges"]))
        want = tuple(float(getattr(decoded, f)[0]) for f in COMMAND_FIELDS)
        assert _scalar_codec(case["ranges"]).decode_command(bytes.fromhex(case["hex"])) == want
    codec = _scalar_codec(VECTORS["commands"][0]["ranges"])
    with pytest.raises(MitCodecError, match="8 bytes"):
        codec.decode_command(b"\x00" * 7)
    with pytest.raises(MitCodecError, match="6 bytes"):
        codec.decode_reply(b"\x00" * 8)
    with pytest.raises(MitCodecError, match="v: nan"):
        codec.encode_reply(1, 0.0, float("nan"), 0.0)
    with pytest.raises(MitCodecError, match="one byte"):
        codec.encode_reply(256, 0.0, 0.0, 0.0)


def _scalar_codec(name: str) -> ActuatorCodec:
    r = VECTORS["ranges"][name]
    return ActuatorCodec(**{k: (float(lo), float(hi)) for k, (lo, hi) in r.items()})


def test_hand_checked_bytes() -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    # p = 0 sits at code 32767.5, which rounds up to 0x8000; v, t similarly to 0x800; gains 0.
    frame = encode_commands(0.0, 0.0, 0.0, 0.0, 0.0, ranges)[0]
    assert frame.tobytes() == bytes([0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00])
    top = encode_commands(12.5, 65.0, 2000.0, 100.0, 200.0, ranges)[0]
    assert top.tobytes() == b"\xff" * 8  # every field at its maximum: not a special frame


def test_vectorized_over_joints_with_per_joint_ranges() -> None:
    robot = load_robot("eels")
    ranges = MitRanges.for_robot(robot)
    rng = np.random.default_rng(1)
    p = rng.uniform(-6, 6, robot.n_joints)
    frames = encode_commands(p, 0.0, robot.control.kp, robot.control.kd, 0.0, ranges)
    assert frames.shape == (robot.n_joints, 8)
    decoded = decode_commands(frames, ranges)
    np.testing.assert_allclose(decoded.p, p, atol=0.5 * float(ranges.lsb("p")[0]) + 1e-12)
    np.testing.assert_allclose(decoded.kp, robot.control.kp, atol=0.5 * 2000 / 4095)
    replies = encode_replies(np.array(robot.can_ids()), p, 0.0, 1.0, ranges)
    assert replies[:, 0].tolist() == list(robot.can_ids())


def test_saturates_never_wraps() -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    above = decode_commands(encode_commands(0.0, 0.0, 0.0, 0.0, 1e9, ranges), ranges)
    below = decode_commands(encode_commands(0.0, 0.0, 0.0, 0.0, -1e9, ranges), ranges)
    assert float(above.t[0]) == 200.0
    assert float(below.t[0]) == -200.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("field", COMMAND_FIELDS)
def test_non_finite_values_are_refused_naming_the_field(bad: float, field: str) -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    values = {f: np.zeros(20) for f in COMMAND_FIELDS}
    values[field][7] = bad
    with pytest.raises(MitCodecError, match=rf"^{field}: joint 7 is"):
        encode_commands(*(values[f] for f in COMMAND_FIELDS), ranges)


def test_reply_non_finite_and_bad_id_refused() -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    with pytest.raises(MitCodecError, match="i: joint 0"):
        encode_replies(1, 0.0, 0.0, float("nan"), ranges)
    with pytest.raises(MitCodecError, match="one byte"):
        encode_replies(256, 0.0, 0.0, 0.0, ranges)


def test_special_frames() -> None:
    assert ENTER_MOTOR_MODE.hex() == VECTORS["special"]["enter"]
    assert EXIT_MOTOR_MODE.hex() == VECTORS["special"]["exit"]
    assert SET_ZERO.hex() == VECTORS["special"]["zero"]
    assert special_kind(ENTER_MOTOR_MODE) == "enter"
    assert special_kind(EXIT_MOTOR_MODE) == "exit"
    assert special_kind(SET_ZERO) == "zero"
    assert special_kind(b"\xff" * 8) is None


def test_encoder_never_emits_a_special_frame() -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    lsb = float(ranges.lsb("t")[0])
    for steps in range(6):
        frame = encode_commands(12.5, 65.0, 2000.0, 100.0, 200.0 - steps * lsb, ranges)[0]
        assert special_kind(frame.tobytes()) is None


def test_wrong_frame_lengths() -> None:
    ranges = MitRanges.for_robot(load_robot("eels"))
    with pytest.raises(MitCodecError, match="8 bytes"):
        decode_commands(b"\x00" * 7, ranges)
    with pytest.raises(MitCodecError, match="6 bytes"):
        reply_actuator_id(b"\x01\x02")


@pytest.mark.parametrize(
    "bad", [255.7, 3.5, -0.5, 256, 256.0, -1, -1.0, 2**70, float("nan"), 1 + 2j]
)
def test_reply_ids_must_be_whole_bytes(bad: object) -> None:
    """A fractional id is refused, not truncated; an int too big for int64 is refused as a
    codec error, not an OverflowError (found in mutation testing's review)."""
    ranges = MitRanges.for_robot(load_robot("eels"))
    with pytest.raises(MitCodecError, match=r"actuator_id: .* must be whole numbers 0\.\.255"):
        encode_replies(bad, 0.0, 0.0, 0.0, ranges)


def test_integral_float_ids_are_accepted() -> None:
    ranges = MitRanges.from_model(load_robot("eels").actuator_of(0))
    frames = encode_replies(np.array([0.0, 3.0, 255.0]), 0.0, 0.0, 0.0, ranges)
    assert frames[:, 0].tolist() == [0, 3, 255]


def test_ranges_built_directly_are_checked() -> None:
    good = MitRanges.from_model(load_robot("eels").actuator_of(0))
    low, high = good.p
    with pytest.raises(MitCodecError, match="p range: min must be below max"):
        MitRanges(p=(high, high), v=good.v, kp=good.kp, kd=good.kd, t=good.t, i=good.i)
    with pytest.raises(MitCodecError, match="kd range holds NaN"):
        MitRanges(p=good.p, v=good.v, kp=good.kp, kd=(low, np.nan), t=good.t, i=good.i)


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_the_still_torque_cancels_what_the_zero_rate_adds(name: str) -> None:
    # v_des = 0 has no code: it decodes as +half a step, which the firmware multiplies by kd;
    # t_ff = 0 has none either.  The still torque nets the two to within half a t_ff step.
    robot = load_robot(name)
    ranges = MitRanges.for_robot(robot)
    n = robot.n_joints
    kd = np.full(n, robot.control.kd)

    def push(t: np.ndarray) -> np.ndarray:
        frames = encode_commands(np.zeros(n), np.zeros(n), robot.control.kp, kd, t, ranges)
        decoded = decode_commands(frames, ranges)
        return np.asarray(decoded.kd * decoded.v + decoded.t)

    assert np.all(push(np.zeros(n)) > 0.8)  # measured 0.843 N·m on both robots
    assert np.abs(push(still_torque(ranges, kd))).max() <= ranges.lsb("t").max() / 2
    assert np.all(still_torque(ranges, np.zeros(n)) == 0.0)  # no damping, nothing to cancel
