"""The IMU frames: golden bytes, round trips within half a code, the not-available code for NaN,
the description's [imu] table checked, and cantools decoding ``shared/sensors.dbc`` as the codec
does."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from shared import imu
from shared.dbc import build_sensor_dbc
from shared.errors import ImuCodecError, RobotDescriptionError
from shared.robot import ROBOTS_DIR, load_robot, parse_robot

SHARED = Path(__file__).resolve().parents[2] / "shared"
cantools = pytest.importorskip("cantools")


def test_golden_orientation_frame() -> None:
    # w = 1 (code 16383 = 0x3FFF), x = y = z = 0, seq 5:
    # 0x3FFF << 49 | 5 = 0x7FFE_0000_0000_0005.
    assert imu.encode_orientation(np.array([1.0, 0.0, 0.0, 0.0]), 5) == bytes.fromhex(
        "7ffe000000000005"
    )
    # w = -1 is code -16383 = 0x4001 in 15-bit two's complement; seq 21 keeps its low 4 bits (5).
    frame = imu.encode_orientation(np.array([-1.0, 0.0, 0.0, 0.0]), 21)
    assert int.from_bytes(frame, "big") == (0x4001 << 49) | 5


def test_golden_rate_frame() -> None:
    frame = imu.encode_rate(np.array([0.001, -0.001, 32.767]), 300)
    assert frame == bytes.fromhex("0001ffff7fff2c00")  # seq 300 mod 256 = 0x2c


def test_nan_is_the_not_available_code_both_ways() -> None:
    frame = imu.encode_orientation(np.array([math.nan, 0.0, 0.0, 1.0]), 0)
    q, _ = imu.decode_orientation(frame)
    assert math.isnan(q[0]) and q[3] == 1.0
    rate, _ = imu.decode_rate(imu.encode_rate(np.array([0.0, math.nan, 1.0]), 0))
    assert math.isnan(rate[1]) and rate[2] == pytest.approx(1.0)


def test_values_saturate_and_non_unit_quaternions_survive() -> None:
    q, _ = imu.decode_orientation(imu.encode_orientation(np.array([0.5, 0.0, 0.0, 0.0]), 0))
    assert np.linalg.norm(q) == pytest.approx(0.5, abs=1e-4)  # the receiver sees garbage
    q, _ = imu.decode_orientation(imu.encode_orientation(np.array([9.0, -9.0, 1.0, 1.0]), 0))
    assert list(q) == [1.0, -1.0, 1.0, 1.0]  # saturated, not n/a: norm 2
    rate, _ = imu.decode_rate(imu.encode_rate(np.array([1e6, -1e6, 0.0]), 0))
    assert rate[0] == pytest.approx(32.767) and rate[1] == pytest.approx(-32.767)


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


def test_wrong_shapes_and_lengths_are_refused() -> None:
    with pytest.raises(ImuCodecError, match="4 components"):
        imu.encode_orientation(np.zeros(3), 0)
    with pytest.raises(ImuCodecError, match="3 components"):
        imu.encode_rate(np.zeros(4), 0)
    with pytest.raises(ImuCodecError, match="8 bytes"):
        imu.decode_orientation(bytes(6))
    with pytest.raises(ImuCodecError, match="8 bytes"):
        imu.decode_rate(bytes(7))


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


def _eels_text(imu_table: str) -> str:
    text = (ROBOTS_DIR / "eels.toml").read_text()
    start = text.index("[imu]")
    end = text.index("\n\n", start)
    return text[:start] + imu_table + text[end:]


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            "[imu]\nlink = 11\ncan_id = 256\nrate_hz = 100.0\nmax_angular_rate = 30.0\n"
            "stale_cycles = 10",
            "links 0..10",
        ),
        (
            "[imu]\nlink = 5\ncan_id = 19\nrate_hz = 100.0\nmax_angular_rate = 30.0\n"
            "stale_cycles = 10",
            "taken by a joint",
        ),
        (
            "[imu]\nlink = 5\ncan_id = 256\nrate_hz = 50.0\nmax_angular_rate = 30.0\n"
            "stale_cycles = 10",
            "below the command rate",
        ),
        (
            "[imu]\nlink = 5\ncan_id = 2047\nrate_hz = 100.0\nmax_angular_rate = 30.0\n"
            "stale_cycles = 10",
            "can_id",
        ),
    ],
)
def test_description_refuses_a_bad_imu(table: str, message: str) -> None:
    with pytest.raises(RobotDescriptionError, match=message):
        parse_robot(_eels_text(table))


def test_a_description_without_an_imu_loads() -> None:
    text = (ROBOTS_DIR / "eels.toml").read_text()
    start = text.index("# The heading sensor")
    end = text.index("\n\n", text.index("[imu]"))
    assert parse_robot(text[:start] + text[end + 2 :]).imu is None
