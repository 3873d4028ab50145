"""The position source's frame: golden bytes, NaN as the not-available code, saturation (round
trips and cantools: test_pose_properties.py)."""

from __future__ import annotations

import math

import pytest

from shared import pose
from shared.errors import ImuCodecError


def test_golden_frame() -> None:
    # x = 1 m (1000 = 0x0003E8), y = -0.001 m (-1 = 0xFFFFFF), seq 7.
    assert pose.encode_position(1.0, -0.001, 7) == bytes.fromhex("0003e8ffffff0700")


def test_nan_is_not_available_and_values_saturate() -> None:
    x, y, _ = pose.decode_position(pose.encode_position(math.nan, 1e9, 0))
    assert math.isnan(x) and y == pytest.approx(8388.607)
    with pytest.raises(ImuCodecError, match="8 bytes"):
        pose.decode_position(bytes(5))
