"""The IMU frames: golden bytes, the not-available code for NaN, saturation, refusals, and the
description's [imu] table checked (round trips and cantools: test_imu_properties.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared import imu
from shared.errors import ImuCodecError, RobotDescriptionError
from shared.robot import ROBOTS_DIR, parse_robot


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


def test_wrong_shapes_and_lengths_are_refused() -> None:
    with pytest.raises(ImuCodecError, match="4 components"):
        imu.encode_orientation(np.zeros(3), 0)
    with pytest.raises(ImuCodecError, match="3 components"):
        imu.encode_rate(np.zeros(4), 0)
    with pytest.raises(ImuCodecError, match="8 bytes"):
        imu.decode_orientation(bytes(6))
    with pytest.raises(ImuCodecError, match="8 bytes"):
        imu.decode_rate(bytes(7))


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
