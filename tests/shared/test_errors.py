"""One exception tree: every exception class the project defines derives from SnakegaitError."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import pkgutil
from types import ModuleType

import pytest

from shared.errors import SnakegaitError

PACKAGES = ("shared", "onboard", "firmware_sim", "studio")


def _missing_package(exc: BaseException | None) -> str | None:
    """The module whose absence ``exc`` (or an error that caused it) reports, where its package
    really is not installed; None for any other failure."""
    while exc is not None:
        name = getattr(exc, "name", None)
        if (
            isinstance(exc, ImportError)
            and name
            and importlib.util.find_spec(name.partition(".")[0]) is None
        ):
            return str(name)
        exc = exc.__cause__
    return None


def _import_all(package: str) -> tuple[list[ModuleType], list[str]]:
    """Every module of ``package`` (``__main__`` aside: it runs the command line), and those that
    could not be imported for want of an optional package (the robot venv has no studio extra).
    Any other import error fails the test."""
    names = [package]
    try:
        root = importlib.import_module(package)
    except ImportError as exc:
        if (missing := _missing_package(exc)) is None:
            raise
        return [], [f"{package} (needs {missing})"]
    names += [info.name for info in pkgutil.walk_packages(root.__path__, package + ".")]
    modules, skipped = [], []
    for name in names:
        if name.endswith(".__main__"):
            continue
        try:
            modules.append(importlib.import_module(name))
        except ImportError as exc:
            if (missing := _missing_package(exc)) is None:
                raise
            skipped.append(f"{name} (needs {missing})")
    return modules, skipped


def _exceptions(module: ModuleType) -> list[type[BaseException]]:
    return [
        cls
        for _, cls in inspect.getmembers(module, inspect.isclass)
        if issubclass(cls, BaseException) and cls.__module__ == module.__name__
    ]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_exception_class_of_the_project_derives_from_snakegait_error(package: str) -> None:
    modules, skipped = _import_all(package)
    defined = [cls for module in modules for cls in _exceptions(module)]
    strays = [
        f"{cls.__module__}.{cls.__qualname__}"
        for cls in defined
        if not issubclass(cls, SnakegaitError)
    ]
    assert strays == [], "subclass SnakegaitError (and the builtin base it needs, if any)"
    if skipped:
        pytest.skip(f"not importable without optional packages: {', '.join(skipped)}")
    assert defined, f"found no exception class in {package}: is the walk broken?"


def test_the_tree_keeps_each_errors_builtin_base() -> None:
    """Existing ``except RuntimeError`` / ``except ImportError`` handlers still catch them."""
    from onboard.executor import FaultError  # noqa: PLC0415

    assert issubclass(FaultError, RuntimeError)
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("the studio's errors need the studio extra")
    from studio.extras import StudioDependencyError  # noqa: PLC0415
    from studio.sim.physics import DivergenceError  # noqa: PLC0415

    assert issubclass(DivergenceError, RuntimeError)
    assert issubclass(StudioDependencyError, ImportError)
