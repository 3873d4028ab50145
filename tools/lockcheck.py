"""Do pyproject.toml, the lock files and an installed environment agree?

The lock (``requirements/robot.txt``, ``requirements/workstation.txt``, written by ``make lock``)
pins every distribution with its hashes.  Three questions, each a function here and a mode of
this script:

* :func:`spec_problems`: is the lock still the resolution of ``pyproject.toml``?  The lock
  directory holds ``pyproject.sha256``, the digest of the dependency tables it was resolved from
  (``[project] dependencies``, ``[project.optional-dependencies]``, ``[build-system] requires``);
  beyond that digest, every requirement in those tables must be met by a pinned version of the
  lock that is meant to hold it.  (A dependency edit that the pins happen to meet still moves the
  digest: the lock is refreshed on purpose, never by chance.)
* :func:`installed_problems`: is a running environment exactly a lock?  Same names, same
  versions, nothing more but the project itself.
* :func:`extras`: what an environment holds beyond a lock (``tools/setup.sh`` removes it).

``python tools/lockcheck.py`` checks the spec (exit 1 with one line per problem);
``--installed LOCK`` checks this interpreter's environment against LOCK; ``--extras LOCK`` prints
the names to remove; ``--write-stamp`` records the digest (``make lock`` does).
Standard library and ``packaging`` only.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import re
import sys
import sysconfig
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
LOCK_DIR = ROOT / "requirements"
ROBOT_LOCK = LOCK_DIR / "robot.txt"
WORKSTATION_LOCK = LOCK_DIR / "workstation.txt"
STAMP = LOCK_DIR / "pyproject.sha256"
PROJECT = "snakegait"
# A pin line of pip-compile's output: ``name==version \`` (hashes follow on their own lines).
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)")


def dependency_tables(pyproject: Path) -> dict[str, object]:
    """The tables of ``pyproject`` that a lock is resolved from."""
    data = tomllib.loads(pyproject.read_text())
    project = data.get("project", {})
    return {
        "dependencies": project.get("dependencies", []),
        "optional-dependencies": project.get("optional-dependencies", {}),
        "build-system": data.get("build-system", {}).get("requires", []),
    }


def spec_digest(pyproject: Path) -> str:
    """``sha256:`` of the canonical JSON of :func:`dependency_tables`."""
    text = json.dumps(dependency_tables(pyproject), sort_keys=True, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def read_lock(path: Path) -> dict[str, str]:
    """Canonical name → pinned version of a pip-compile lock file."""
    pins: dict[str, str] = {}
    for line in path.read_text().splitlines():
        if (match := _PIN.match(line)) is not None:
            pins[canonicalize_name(match.group(1))] = match.group(2)
    if not pins:
        raise ValueError(f"{path}: no pinned requirement in it")
    return pins


def _unmet(requirements: list[str], pins: dict[str, str], lock_name: str) -> list[str]:
    problems = []
    for text in requirements:
        requirement = Requirement(text)
        name = canonicalize_name(requirement.name)
        if name not in pins:
            problems.append(f"{lock_name}: {requirement.name} is required but not locked")
        elif not requirement.specifier.contains(Version(pins[name]), prereleases=True):
            problems.append(
                f"{lock_name}: {requirement.name}=={pins[name]} does not meet {requirement}"
            )
    return problems


def spec_problems(
    pyproject: Path = ROOT / "pyproject.toml",
    robot_lock: Path = ROBOT_LOCK,
    workstation_lock: Path = WORKSTATION_LOCK,
    stamp: Path = STAMP,
) -> list[str]:
    """Every way the locks fail to be the resolution of ``pyproject`` (empty: they agree)."""
    problems = []
    if not stamp.is_file():
        problems.append(f"{stamp.name} is missing: run `make lock`")
    elif (recorded := stamp.read_text().strip()) != (digest := spec_digest(pyproject)):
        problems.append(
            f"pyproject.toml's dependency tables changed since the lock ({recorded} != "
            f"{digest}): run `make lock`"
        )
    tables = dependency_tables(pyproject)
    base = list(tables["dependencies"])  # type: ignore[call-overload]  # a TOML array
    build = list(tables["build-system"])  # type: ignore[call-overload]
    extras: dict[str, list[str]] = tables["optional-dependencies"]  # type: ignore[assignment]
    robot, workstation = read_lock(robot_lock), read_lock(workstation_lock)
    problems += _unmet(base + build, robot, robot_lock.name)
    everything = base + build + [r for group in extras.values() for r in group]
    problems += _unmet(everything, workstation, workstation_lock.name)
    # The robot install is the workstation's base: the same versions where both pin a name.
    for name, version in robot.items():
        if workstation.get(name, version) != version:
            problems.append(
                f"{name} is {version} in {robot_lock.name} but {workstation[name]} in "
                f"{workstation_lock.name}"
            )
    return problems


def installed() -> dict[str, str]:
    """Canonical name → version of every distribution this interpreter's environment holds:
    what is installed in its site-packages, not whatever a package puts on ``sys.path`` (Ray
    adds its vendored ``thirdparty_files``, colorama and psutil with their metadata, once it is
    imported)."""
    paths = sysconfig.get_paths()
    folders = list(dict.fromkeys([paths["purelib"], paths["platlib"]]))
    found: dict[str, str] = {}
    for dist in importlib.metadata.distributions(path=folders):
        name = dist.metadata["Name"]
        if name:
            found[canonicalize_name(name)] = dist.version
    return found


def installed_problems(lock: Path) -> list[str]:
    """Every difference between this environment and ``lock`` (the project itself aside)."""
    pins, present = read_lock(lock), installed()
    present.pop(PROJECT, None)
    problems = [
        f"{name} {pins[name]} is locked but {present.get(name, 'missing')}"
        for name in sorted(pins)
        if present.get(name) != pins[name]
    ]
    problems += [f"{name} {present[name]} is installed but not locked" for name in extras(lock)]
    return problems


def extras(lock: Path) -> list[str]:
    """Names installed here that ``lock`` does not hold (the project itself aside)."""
    pins = read_lock(lock)
    return sorted(name for name in installed() if name not in pins and name != PROJECT)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--installed", type=Path, metavar="LOCK", help="check this environment")
    mode.add_argument("--extras", type=Path, metavar="LOCK", help="print names beyond LOCK")
    mode.add_argument("--write-stamp", action="store_true", help="record pyproject's digest")
    args = parser.parse_args(argv)
    if args.write_stamp:
        STAMP.write_text(spec_digest(ROOT / "pyproject.toml") + "\n")
        return 0
    if args.extras is not None:
        print(" ".join(extras(args.extras)))
        return 0
    problems = installed_problems(args.installed) if args.installed else spec_problems()
    for line in problems:
        print(f"lockcheck: {line}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
