"""The IMU frames' properties: round trips within half a code, and cantools decoding
``shared/sensors.dbc`` as the codec does (hypothesis and cantools: the workstation's tests)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shared import imu
from shared.dbc import build_sensor_dbc
from shared.robot import load_robot

hypothesis = pytest.importorskip("hypothesis")
cantools = pytest.importorskip("cantools")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared"


@given(
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
    st.integers(0, 10_000),
)
def test_round_trip_within_half_a_code(q: list[float], w: list[float], seq: int) -> None:
    got_q, seq_q = imu.decode_orientation(imu.encode_orientation(np.array(q), seq))
    got_w, seq_w = imu.decode_rate(imu.encode_rate(np.array(w), seq))
    assert np.all(np.abs(got_q - q) <= 0.5 / imu.QUATERNION_SCALE + 1e-12)
    assert np.all(np.abs(got_w - w) <= 0.5 * imu.RATE_LSB + 1e-12)
    assert seq_q == seq % 16 and seq_w == seq % 256


@pytest.mark.parametrize("robot", ["eels", "seels"])
def test_committed_imu_dbc_matches_the_builder(robot: str) -> None:
    assert (SHARED / "sensors.dbc").read_text() == build_sensor_dbc(load_robot(robot)), (
        "shared/sensors.dbc is stale: regenerate with `make dbc`"
    )


@given(
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    st.lists(st.floats(-30.0, 30.0), min_size=3, max_size=3),
    st.integers(0, 255),
)
def test_cantools_decodes_what_the_codec_encodes(q: list[float], w: list[float], seq: int) -> None:
    db = cantools.database.load_file(str(SHARED / "sensors.dbc"))
    robot = load_robot("eels")
    assert robot.imu is not None
    orientation = db.decode_message(
        robot.imu.can_id, imu.encode_orientation(np.array(q), seq), decode_choices=False
    )
    rate = db.decode_message(
        robot.imu.can_id + 1, imu.encode_rate(np.array(w), seq), decode_choices=False
    )
    got_q, _ = imu.decode_orientation(imu.encode_orientation(np.array(q), seq))
    got_w, _ = imu.decode_rate(imu.encode_rate(np.array(w), seq))
    for k, axis in enumerate("wxyz"):
        assert orientation[f"Q_{axis}"] == pytest.approx(got_q[k], abs=1e-12)
    for k, axis in enumerate("xyz"):
        assert rate[f"W_{axis}"] == pytest.approx(got_w[k], abs=1e-12)
    assert orientation["Seq"] == seq % 16 and rate["Seq"] == seq


def test_cantools_names_the_not_available_code() -> None:
    db = cantools.database.load_file(str(SHARED / "sensors.dbc"))
    frame = imu.encode_orientation(np.array([math.nan, 0.0, 0.0, 0.0]), 0)
    decoded = db.decode_message(256, frame)
    assert str(decoded["Q_w"]) == "not available"
