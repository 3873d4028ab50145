"""The install is the lock: pyproject.toml and requirements/*.txt agree, and this environment
holds exactly requirements/workstation.txt (tools/setup.sh installs it with hashes, whatever
newer releases the index holds).  Before the lock, a mypy release turned CI red overnight."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _lockcheck() -> ModuleType:
    spec = importlib.util.spec_from_file_location("lockcheck", ROOT / "tools" / "lockcheck.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["lockcheck"] = module
    spec.loader.exec_module(module)
    return module


lockcheck = _lockcheck()


def test_the_lock_is_the_resolution_of_pyproject() -> None:
    assert lockcheck.spec_problems() == []


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('"mypy==2.5.0"', '"mypy==2.6.0"', "mypy==2.5.0 does not meet mypy==2.6.0"),
        ('"numpy>=1.26"', '"numpy>=1.26",\n    "tomli-w>=1"', "tomli-w is required but not locked"),
        ('"tqdm>=4.66"', '"tqdm>=4.66.1"', "dependency tables changed since the lock"),
    ],
)
def test_a_pyproject_edit_without_make_lock_is_caught(
    tmp_path: Path, old: str, new: str, expected: str
) -> None:
    text = (ROOT / "pyproject.toml").read_text()
    assert old in text
    edited = tmp_path / "pyproject.toml"
    edited.write_text(text.replace(old, new))
    problems = lockcheck.spec_problems(pyproject=edited)
    assert any(expected in line for line in problems), problems


def test_a_stale_or_missing_stamp_is_caught(tmp_path: Path) -> None:
    stamp = tmp_path / "pyproject.sha256"
    assert any("missing" in p for p in lockcheck.spec_problems(stamp=stamp))
    stamp.write_text("sha256:" + "0" * 64 + "\n")
    assert any("changed since the lock" in p for p in lockcheck.spec_problems(stamp=stamp))


def test_robot_and_workstation_locks_pin_the_robot_set_alike(tmp_path: Path) -> None:
    robot = tmp_path / "robot.txt"
    text = lockcheck.ROBOT_LOCK.read_text()
    version = lockcheck.read_lock(lockcheck.ROBOT_LOCK)["pydantic"]
    robot.write_text(text.replace(f"pydantic=={version}", "pydantic==2.6.0"))
    problems = lockcheck.spec_problems(robot_lock=robot)
    assert any("pydantic is 2.6.0 in robot.txt" in p for p in problems), problems


def test_the_checkers_are_pinned_exactly() -> None:
    tables = lockcheck.dependency_tables(ROOT / "pyproject.toml")
    dev = tables["optional-dependencies"]["dev"]
    for checker in ("pytest", "hypothesis", "ruff", "mypy", "import-linter", "mutmut"):
        (spec,) = [r for r in dev if r.split("=")[0].split(">")[0] == checker]
        assert f"{checker}==" in spec, spec


@pytest.mark.skipif(
    not (Path(sys.prefix) / ".snakegait-installed").is_file(),
    reason="only in the venv tools/setup.sh made",
)
def test_this_environment_is_exactly_the_workstation_lock() -> None:
    assert lockcheck.installed_problems(lockcheck.WORKSTATION_LOCK) == []


def test_installed_problems_name_a_version_drift(tmp_path: Path) -> None:
    lock = tmp_path / "lock.txt"
    text = lockcheck.WORKSTATION_LOCK.read_text()
    version = lockcheck.read_lock(lockcheck.WORKSTATION_LOCK)["numpy"]
    lock.write_text(text.replace(f"numpy=={version}", "numpy==1.26.0"))
    problems = lockcheck.installed_problems(lock)
    assert f"numpy 1.26.0 is locked but {version}" in problems


def test_what_a_package_puts_on_sys_path_is_not_counted_as_installed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ray, once imported, puts its vendored copies (colorama, psutil, with their metadata) on
    sys.path: they are not distributions of this environment."""
    vendored = tmp_path / "snakegait_vendored_probe-1.0.dist-info"
    vendored.mkdir()
    (vendored / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: snakegait-vendored-probe\nVersion: 1.0\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "snakegait-vendored-probe" not in lockcheck.installed()
    assert "numpy" in lockcheck.installed()
