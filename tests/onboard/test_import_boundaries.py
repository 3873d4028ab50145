"""The one-way arrows, checked in a fresh interpreter (import-linter checks them statically too)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

import shared

HEAVY = ("torch", "mujoco", "gymnasium", "scipy", "stable_baselines3", "rerun")
# firmware_sim's physics plant is the one module allowed to import mujoco.
FIRMWARE_SIM_PHYSICS = ("firmware_sim.plants.mujoco_plant",)

PROBE = r"""
import importlib, json, pkgutil, sys
packages, skip = sys.argv[1].split(","), set(sys.argv[2].split(",")) - {""}
imported = []
for package in packages:
    module = importlib.import_module(package)
    imported.append(package)
    for info in pkgutil.walk_packages(module.__path__, package + "."):
        if info.name.endswith(".__main__") or info.name in skip:
            continue
        importlib.import_module(info.name)
        imported.append(info.name)
print(json.dumps({"imported": imported, "modules": sorted(sys.modules)}))
"""


def _fresh_import(packages: list[str], skip: tuple[str, ...] = ()) -> dict[str, list[str]]:
    result = subprocess.run(
        [sys.executable, "-c", PROBE, ",".join(packages), ",".join(skip)],
        capture_output=True,
        text=True,
        check=True,
        env={k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"},
    )
    loaded: dict[str, list[str]] = json.loads(result.stdout)
    return loaded


def _heavy(modules: list[str]) -> list[str]:
    return sorted({m.split(".")[0] for m in modules} & set(HEAVY))


def test_onboard_and_shared_import_nothing_heavy() -> None:
    loaded = _fresh_import(["shared", "onboard"])
    assert "onboard.cli" in loaded["imported"]
    assert "shared.minisign" in loaded["imported"]
    assert _heavy(loaded["modules"]) == []
    assert not any(m == "studio" or m.startswith("studio.") for m in loaded["modules"])


def test_firmware_sim_imports_nothing_heavy_outside_its_physics_plant() -> None:
    loaded = _fresh_import(["firmware_sim"], skip=FIRMWARE_SIM_PHYSICS)
    assert "firmware_sim.cli" in loaded["imported"]
    assert _heavy(loaded["modules"]) == []
    assert not any(m.split(".")[0] in ("studio", "onboard") for m in loaded["modules"])


@pytest.mark.skipif(
    os.environ.get("SNAKEGAIT_ROBOT_VENV") != "1", reason="only in the minimal robot venv"
)
def test_robot_venv_has_no_heavy_packages_at_all() -> None:
    # In `pip install .` (no extras) none of these may even be installed.
    assert [name for name in HEAVY if importlib.util.find_spec(name) is not None] == []
    assert "site-packages" in (shared.__file__ or ""), "tests must run against the installed wheel"
