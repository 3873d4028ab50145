"""Where the studio's committed artefacts are, in a checkout and in an installed package alike.

The zoo (trained policies, the report's gaits and its cases), the experiments' configs: package
data (``pyproject.toml``'s ``[tool.setuptools.package-data]``), found with
``importlib.resources`` — the one definition every module imports.  A path written in a config
or a report case as ``studio/...`` resolves against :data:`PACKAGE_ROOT`, the folder holding the
``studio`` package: the checkout's root, or ``site-packages`` when installed.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

STUDIO = Path(str(files("studio")))
PACKAGE_ROOT = STUDIO.parent
ZOO = STUDIO / "zoo"
ZOO_GAITS = ZOO / "gaits"
CONFIG_DIR = STUDIO / "configs"


def package_path(text: str | Path) -> Path:
    """``text`` as a path: absolute as given, relative against :data:`PACKAGE_ROOT`."""
    path = Path(text)
    return path if path.is_absolute() else PACKAGE_ROOT / path


def shown(path: Path) -> str:
    """``path`` as a report or a log names it: relative to :data:`PACKAGE_ROOT` when inside it
    (``studio/zoo/gaits/…``, the same in a checkout and installed), else as it is."""
    try:
        return path.resolve().relative_to(PACKAGE_ROOT.resolve()).as_posix()
    except ValueError:
        return str(path)
