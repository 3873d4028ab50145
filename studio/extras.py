"""Clear errors when the optional ``studio`` dependencies are missing."""

from __future__ import annotations

import importlib
from types import ModuleType


class StudioDependencyError(ImportError):
    """A studio feature needs a package from the ``studio`` extra."""


def require(module: str) -> ModuleType:
    """Import ``module`` or raise StudioDependencyError with the install command."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise StudioDependencyError(
            f"{module} is needed here but not installed; install the studio extra: "
            "pip install 'snakegait[studio]' (torch first: pip install torch==2.13.0)"
        ) from exc
