"""How the studio imports its third-party packages, and the error when one is missing.

The studio needs the ``studio`` extra (``pip install 'snakegait[studio]'``; pyproject's
``[project.optional-dependencies]``).  Its packages are of two kinds, and each kind has one way
in (``tests/studio/test_extras.py`` holds the code to it):

* :data:`CORE` (mujoco, gymnasium; numpy comes with the base install) is what the physics
  (``studio.sim``) and the task (``studio.task``) are built on, and nearly every command loads
  it.  Modules import it normally, at the top (``import mujoco``, ``import gymnasium as gym``),
  so mypy sees its types.  ``studio/__init__.py`` calls :func:`check_core` first, so without
  one the studio fails with the install command instead of a bare ModuleNotFoundError.
* :data:`OPTIONAL` is needed by only some commands: scipy (fit, distill, annealed chain
  fitting), cma (search, tune), stable_baselines3 with torch, cloudpickle and tqdm (train, load
  a policy), rerun (view), matplotlib (figures); ray, of its own extra ``cluster`` (sweep, and
  search or report with ``--address``).  It is imported only through :func:`require`,
  in the function that uses it, so other commands never load it and the one that does fails
  with :class:`StudioDependencyError` and the install command.  A module that needs one as it
  is imported (a base class, or a module that is all about it, as ``studio.view.recording`` is
  about rerun) calls ``require`` at its top and is itself imported only where it is used; where
  mypy should check against the real types, it imports the same name under ``TYPE_CHECKING``
  (mypy reads that branch, the program runs the other)::

      if TYPE_CHECKING:
          import rerun as rr
      else:
          rr = require("rerun")

No studio module catches ImportError itself.  (firmware_sim may not import the studio: its one
optional import, mujoco in its physics plant, re-raises ImportError with the same command.)
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from shared.errors import SnakegaitError

CORE = ("mujoco", "gymnasium")
OPTIONAL = (
    "scipy",
    "cma",
    "stable_baselines3",
    "torch",
    "cloudpickle",
    "tqdm",
    "rerun",
    "matplotlib",
    "ray",
)
_INSTALL = "pip install 'snakegait[studio]' (torch first: pip install torch==2.13.0)"
# The packages of another extra than ``studio``, by top-level module.
_OTHER_EXTRA = {"ray": "pip install 'snakegait[cluster]' (Ray, for sweeps and --address)"}


class StudioDependencyError(SnakegaitError, ImportError):
    """A studio feature needs a package of the ``studio`` extra that is not installed; ``name``
    is the module that is missing."""


def require(module: str) -> ModuleType:
    """Import ``module`` (a dotted name) and return it.

    Raises StudioDependencyError, naming the module and the install command, if it or a
    package it needs is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        other = _OTHER_EXTRA.get(module.split(".", maxsplit=1)[0])
        how = f"install it: {other}" if other else f"install the studio extra: {_INSTALL}"
        raise StudioDependencyError(
            f"{module} is needed here but not installed; {how}", name=exc.name or module
        ) from exc


def check_core() -> None:
    """Find (without importing) every :data:`CORE` package.

    Raises StudioDependencyError, naming the missing ones and the install command.
    """
    missing = [name for name in CORE if importlib.util.find_spec(name) is None]
    if missing:
        raise StudioDependencyError(
            f"the studio needs {', '.join(missing)} (not installed); install the studio extra: "
            f"{_INSTALL}",
            name=missing[0],
        )
