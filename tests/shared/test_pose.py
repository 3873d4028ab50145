"""The position source's frame: golden bytes, round trips within half a millimetre, NaN as the
not-available code, and cantools decoding ``shared/sensors.dbc`` as the codec does."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shared import pose
from shared.errors import ImuCodecError
from shared.robot import load_robot

SHARED = Path(__file__).resolve().parents[2] / "shared"
cantools = pytest.importorskip("cantools")


def test_golden_frame() -> None:
    # x = 1 m (1000 = 0x0003E8), y = -0.001 m (-1 = 0xFFFFFF), seq 7.
    assert pose.encode_position(1.0, -0.001, 7) == bytes.fromhex("0003e8ffffff0700")


def test_nan_is_not_available_and_values_saturate() -> None:
    x, y, _ = pose.decode_position(pose.encode_position(math.nan, 1e9, 0))
    assert math.isnan(x) and y == pytest.approx(8388.607)
    with pytest.raises(ImuCodecError, match="8 bytes"):
        pose.decode_position(bytes(5))


@given(st.floats(-8000, 8000), st.floats(-8000, 8000), st.integers(0, 1000))
def test_round_trip_and_cantools_agree(x: float, y: float, seq: int) -> None:
    frame = pose.encode_position(x, y, seq)
    got_x, got_y, got_seq = pose.decode_position(frame)
    assert abs(got_x - x) <= 0.0005 + 1e-9 and abs(got_y - y) <= 0.0005 + 1e-9
    assert got_seq == seq % 256
    robot = load_robot("eels")
    assert robot.pose is not None
    db = cantools.database.load_file(str(SHARED / "sensors.dbc"))
    decoded = db.decode_message(robot.pose.can_id, frame, decode_choices=False)
    assert decoded["X"] == pytest.approx(got_x, abs=1e-9)
    assert decoded["Y"] == pytest.approx(got_y, abs=1e-9)
    assert decoded["Seq"] == seq % 256
