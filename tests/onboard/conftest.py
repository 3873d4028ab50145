"""Fixtures the onboard tests share."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair


@pytest.fixture
def signed(tmp_path: Path, example_gait_dict: dict[str, Any]):  # type: ignore[no-untyped-def]
    key = generate_key()
    keys = tmp_path / "keys"
    write_key_pair(key, keys, "studio")
    (keys / "studio.key").unlink()  # the robot holds public keys only

    def write(data: dict[str, Any], name: str = "gait.json", sign: bool = True) -> Path:
        path = tmp_path / name
        path.write_text(json.dumps(data, indent=2))
        if sign:
            sign_gait(path, key)
        return path

    return write, keys
