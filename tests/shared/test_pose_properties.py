"""The position frame's properties: round trips within half a millimetre, and cantools decoding
``shared/sensors.dbc`` as the codec does (hypothesis and cantools: the workstation's tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from shared import pose
from shared.robot import load_robot

hypothesis = pytest.importorskip("hypothesis")
cantools = pytest.importorskip("cantools")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared"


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
