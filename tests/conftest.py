"""Fixtures shared by the whole suite: the repository root and real vcan channels."""

from __future__ import annotations

import importlib.util
import math
import os
import sys
from pathlib import Path
from types import ModuleType

import pytest

from shared.robot import description_hash, load_robot

REPO = Path(__file__).resolve().parent.parent
VCAN_HOWTO = (
    "run them with `make test-vcan` (real SocketCAN inside User-Mode Linux when the kernel lacks "
    "CAN), or on a Linux host with CAN: sudo modprobe vcan; sudo ip link add dev vcan0 type vcan; "
    "sudo ip link set vcan0 mtu 72; sudo ip link set up vcan0"
)


def load_script(name: str, relative: str) -> ModuleType:
    """A script of the repository (tools/, benchmarks/: not packages) as module ``name``;
    registered in sys.modules, which its dataclasses need.  Raises ImportError if missing."""
    spec = importlib.util.spec_from_file_location(name, REPO / relative)
    if spec is None or spec.loader is None:
        raise ImportError(f"{relative} is missing")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


# tools/vcan/run.py (stdlib only): the one place that decides whether vcan is here.
VCAN_HARNESS = load_script("vcan_harness", "tools/vcan/run.py")


def _vcan(channel: str) -> str:
    if VCAN_HARNESS.host_has_vcan(channel):
        return channel
    if os.environ.get("SNAKEGAIT_VCAN") == "required":
        pytest.fail(f"the vcan harness promised {channel}, but it cannot be bound here")
    pytest.skip(f"no usable {channel} on this host: {VCAN_HOWTO}")


@pytest.fixture
def vcan0() -> str:
    """Name of a real, up vcan interface; fails inside the harness if it is missing."""
    return _vcan("vcan0")


@pytest.fixture
def vcan1() -> str:
    return _vcan("vcan1")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


def _example_gait_dict(robot_name: str = "eels", k: int = 2) -> dict[str, object]:
    """A valid, uncertified Fourier gait for a bundled robot, as plain JSON data."""
    robot = load_robot(robot_name)
    joints = []
    for n, joint in enumerate(robot.joints):
        components = [
            {
                "amplitude": 0.3 / (c + 1),
                "frequency_hz": 0.5 * (c + 1),
                "phase": (0.7 * n + c) % (2 * math.pi),  # a phase within one turn
            }
            for c in range(k)
        ]
        joints.append({"joint": joint.name, "offset": 0.01 * n, "components": components})
    return {
        "schema_version": 1,
        "gait_id": f"{robot_name}-example-1",
        "robot": {"name": robot.name, "description_hash": description_hash(robot)},
        "form": {"kind": "fourier", "joints": joints},
        "duration": "periodic",
        "ramp_in": 2.0,
        "ramp_out": 2.0,
        "provenance": {"created_at": "2026-12-13T00:00:00Z", "code_version": "test"},
    }


@pytest.fixture
def example_gait_dict() -> dict[str, object]:
    return _example_gait_dict()


@pytest.fixture
def gait_dict_for():  # type: ignore[no-untyped-def]
    return _example_gait_dict
