"""The studio's one rule for third-party imports (``studio.extras``), and its missing-package
error."""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
import tomllib
from pathlib import Path

import pytest

from shared.errors import SnakegaitError
from studio import extras
from studio.extras import CORE, OPTIONAL, StudioDependencyError, check_core, require

REPO = Path(__file__).resolve().parents[2]
STUDIO = REPO / "studio"
MISSING = "snakegait_no_such_module"


def test_require_returns_the_module() -> None:
    assert require("json") is json


def test_require_of_a_missing_module_says_how_to_install_it() -> None:
    with pytest.raises(StudioDependencyError, match=r"pip install 'snakegait\[studio\]'") as info:
        require(f"{MISSING}.sub")
    error = info.value
    assert isinstance(error, SnakegaitError) and isinstance(error, ImportError)
    assert error.name == MISSING and f"{MISSING}.sub is needed here" in str(error)


def test_a_missing_core_package_is_named_with_the_install_command(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    check_core()  # this venv has the studio extra
    monkeypatch.setattr(extras, "CORE", ("mujoco", MISSING))
    with pytest.raises(StudioDependencyError, match=rf"needs {MISSING} \(not installed\).*pip"):
        check_core()


def _normalised(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_package_of_the_studio_extra_is_core_or_optional() -> None:
    """A package added to the extra must be given a kind in ``studio.extras``."""
    extra = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]["studio"]
    modules: dict[str, set[str]] = {}
    for module, dists in importlib.metadata.packages_distributions().items():
        for dist in dists:
            modules.setdefault(_normalised(dist), set()).add(module)
    unclassified = [
        requirement
        for requirement in extra
        if not modules.get(_normalised(re.split(r"[<>=!~;\[ ]", requirement)[0]), set())
        & set(CORE + OPTIONAL)
    ]
    assert unclassified == []


def _type_checking_only(tree: ast.Module) -> set[int]:
    """ids of the statements under ``if TYPE_CHECKING:`` (what mypy reads, the program not)."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) in (
            "TYPE_CHECKING",
            "typing.TYPE_CHECKING",
        ):
            inside |= {id(child) for statement in node.body for child in ast.walk(statement)}
    return inside


def _breaches(path: Path) -> list[str]:
    """Where ``path`` imports a third-party package other than by the rule."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only = _type_checking_only(tree)
    where = path.relative_to(REPO).as_posix()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in typing_only:
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:  # relative imports are the project's own
                names = [node.module] if node.level == 0 and node.module else []
            found += [
                f"{where}:{node.lineno}: import {name}: optional, use require()"
                for name in names
                if name.partition(".")[0] in OPTIONAL
            ]
        elif isinstance(node, ast.Call) and ast.unparse(node.func) == "require" and node.args:
            argument = node.args[0]
            name = argument.value if isinstance(argument, ast.Constant) else None
            if not isinstance(name, str) or name.partition(".")[0] not in OPTIONAL:
                found.append(
                    f"{where}:{node.lineno}: require({ast.unparse(argument)}): only OPTIONAL "
                    "packages go through require() (CORE imports normally)"
                )
        elif isinstance(node, ast.ExceptHandler) and node.type is not None:
            caught = ast.unparse(node.type)
            if where != "studio/extras.py" and re.search(
                r"\b(ImportError|ModuleNotFoundError)\b", caught
            ):
                found.append(f"{where}:{node.lineno}: except {caught}: use require()")
    return found


def test_the_studio_imports_its_packages_by_the_one_rule() -> None:
    breaches = {
        path.relative_to(REPO).as_posix(): _breaches(path) for path in sorted(STUDIO.rglob("*.py"))
    }
    assert [b for found in breaches.values() for b in found] == []
