"""The DBC file decodes, with cantools, what the codec encodes (within one LSB)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shared.dbc import build_dbc
from shared.mit import MitRanges, decode_commands
from shared.robot import load_robot

cantools = pytest.importorskip("cantools")

SHARED = Path(__file__).resolve().parents[2] / "shared"
VECTORS = json.loads((SHARED / "vectors/mit.json").read_text())
COMMAND_SIGNALS = {"p": "P_des", "v": "V_des", "kp": "Kp", "kd": "Kd", "t": "T_ff"}
REPLY_SIGNALS = {"p": "P", "v": "V", "i": "I"}


@pytest.fixture(scope="module")
def db():  # type: ignore[no-untyped-def]
    return cantools.database.load_file(str(SHARED / "actuator.dbc"))


@pytest.mark.parametrize("robot", ["eels", "seels"])
def test_committed_dbc_matches_the_builder(robot: str) -> None:
    assert (SHARED / "actuator.dbc").read_text() == build_dbc(load_robot(robot)), (
        "shared/actuator.dbc is stale: regenerate with `python -m shared.dbc > shared/actuator.dbc`"
    )


def test_messages_cover_every_actuator(db) -> None:  # type: ignore[no-untyped-def]
    robot = load_robot("eels")
    ids = {m.frame_id for m in db.messages}
    assert ids == {robot.host_can_id, *robot.can_ids()}
    command = db.get_message_by_frame_id(1)
    assert command.length == 8
    assert {s.byte_order for s in command.signals} == {"big_endian"}
    assert db.get_message_by_frame_id(robot.host_can_id).length == 6


def _dbc_cases(kind: str) -> list[dict[str, object]]:
    return [c for c in VECTORS[kind] if c["ranges"] == "qdd200"]


def test_enough_vectors_in_the_dbc_ranges() -> None:
    assert len(_dbc_cases("commands")) + len(_dbc_cases("replies")) >= 40


@pytest.mark.parametrize("case", _dbc_cases("commands"), ids=lambda c: str(c["name"]))
def test_cantools_decodes_every_command_vector(db, case) -> None:  # type: ignore[no-untyped-def]
    ranges = MitRanges.for_robot(load_robot("eels"))
    decoded = db.decode_message(1, bytes.fromhex(case["hex"]), decode_choices=False)
    for field, signal in COMMAND_SIGNALS.items():
        low, high = (float(x[0]) for x in getattr(ranges, field))
        want = min(max(float(case["fields"][field]), low), high)
        lsb = float(ranges.lsb(field)[0])
        if "collide" in str(case["name"]) and field == "t":
            want -= 2 * lsb  # lowered to 0xFFB by the encoder: see shared.mit
        assert decoded[signal] == pytest.approx(want, abs=lsb), signal


@pytest.mark.parametrize("case", _dbc_cases("replies"), ids=lambda c: str(c["name"]))
def test_cantools_decodes_every_reply_vector(db, case) -> None:  # type: ignore[no-untyped-def]
    ranges = MitRanges.for_robot(load_robot("eels"))
    decoded = db.decode_message(0, bytes.fromhex(case["hex"]), decode_choices=False)
    assert decoded["Actuator_ID"] == case["actuator_id"]
    for field, signal in REPLY_SIGNALS.items():
        low, high = (float(x[0]) for x in getattr(ranges, field))
        want = min(max(float(case["fields"][field]), low), high)
        assert decoded[signal] == pytest.approx(want, abs=float(ranges.lsb(field)[0])), signal


def test_cantools_encodes_what_the_codec_decodes(db) -> None:  # type: ignore[no-untyped-def]
    # The other direction: a DBC-driven tool's frame decodes in our codec to the same values.
    ranges = MitRanges.for_robot(load_robot("eels"))
    data = db.encode_message(
        1, {"P_des": 1.0, "V_des": -2.0, "Kp": 1000.0, "Kd": 50.0, "T_ff": 3.0}
    )
    decoded = decode_commands(bytes(data), ranges)
    for field, value in {"p": 1.0, "v": -2.0, "kp": 1000.0, "kd": 50.0, "t": 3.0}.items():
        assert float(getattr(decoded, field)[0]) == pytest.approx(
            value, abs=float(ranges.lsb(field)[0])
        )
