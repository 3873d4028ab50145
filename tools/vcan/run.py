#!/usr/bin/env python3
"""Run a command where real SocketCAN (vcan0, vcan1) exists.

On a host whose kernel has AF_CAN and a ``vcan0`` that is up, the command runs here.  Otherwise
(this project's CI machines: ``# CONFIG_CAN is not set``) it boots Debian's User-Mode Linux with the
host's filesystem as its root, loads the CAN modules, creates ``vcan0``/``vcan1`` (CAN FD
capable) and runs the command inside, in one boot.  Either way the command sees
``SNAKEGAIT_VCAN=required``, which turns a missing vcan from a skip into a failure.  Only where
neither AF_CAN nor UML exists does it run the command without that flag, so the vcan tests skip
and say how to get vcan.

Standard library only: this runs before any virtual environment exists.

    python3 tools/vcan/run.py [--timeout S] [--mem SIZE] [--force-uml] -- COMMAND [ARG ...]

Exit status: the command's; 124 on time-out; 125 if the guest could not be set up.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
BUILD = REPO / "build" / "vcan"
UML_MODULES = Path("/usr/lib/uml/modules")
CAN_MODULES = (
    "net/can/can.ko",
    "net/can/can-raw.ko",
    "net/can/can-bcm.ko",
    "drivers/net/can/dev/can-dev.ko",
    "drivers/net/can/vcan.ko",
)
# Environment the guest job inherits (the guest's init starts with an empty environment).
PASSED_ENV = ("PATH", "VIRTUAL_ENV", "PYTHONPATH", "CI", "PYTEST_ADDOPTS", "TERM", "NO_COLOR")


def host_has_vcan(channel: str = "vcan0") -> bool:
    """True when this kernel speaks AF_CAN and ``channel`` is an up interface."""
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    with sock:
        try:
            sock.bind((channel,))
        except OSError:
            return False
    operstate = Path(f"/sys/class/net/{channel}/operstate")
    return operstate.exists() and operstate.read_text().strip() in ("up", "unknown")


def find_uml() -> tuple[Path, Path] | None:
    """The UML kernel binary and its module tree, or None when UML is not installed."""
    binary = shutil.which("linux.uml") or shutil.which("linux")
    if binary is None or not UML_MODULES.is_dir():
        return None
    trees = sorted(p for p in UML_MODULES.iterdir() if (p / "kernel" / CAN_MODULES[-1]).exists())
    if not trees:
        return None
    return Path(binary), trees[-1]


def build_shim() -> Path:
    """Compile the ptrace xstate shim (see its source for why) if it is missing or stale."""
    source = HERE / "ptrace_xstate_shim.c"
    target = BUILD / "ptrace_xstate_shim.so"
    if not target.exists() or target.stat().st_mtime < source.stat().st_mtime:
        BUILD.mkdir(parents=True, exist_ok=True)
        compiler = shutil.which("gcc") or shutil.which("cc")
        if compiler is None:
            sys.exit("vcan: gcc is needed to build the UML ptrace shim (apt-get install gcc)")
        subprocess.run(
            [compiler, "-O2", "-shared", "-fPIC", "-o", str(target), str(source), "-ldl"],
            check=True,
        )
    return target


def write_job(command: list[str]) -> Path:
    """The shell script the guest runs: the passed environment, then the command."""
    BUILD.mkdir(parents=True, exist_ok=True)
    lines = ["#!/bin/sh"]
    for name in PASSED_ENV:
        if name in os.environ:
            lines.append(f"export {name}={shlex.quote(os.environ[name])}")
    lines.append("export SNAKEGAIT_VCAN=required SNAKEGAIT_VCAN_HOST=uml")
    lines.append(f"cd {shlex.quote(os.getcwd())}")
    lines.append("exec " + shlex.join(command))
    job = BUILD / "job.sh"
    job.write_text("\n".join(lines) + "\n")
    return job


def run_guarded(argv: list[str], env: dict[str, str], timeout_s: float) -> int:
    """Run argv in its own process group; on time-out kill the whole group and return 124."""
    proc = subprocess.Popen(argv, env=env, start_new_session=True)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        print(f"vcan: time-out after {timeout_s:.0f} s, killing {argv[0]}", file=sys.stderr)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return 124
    except KeyboardInterrupt:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise


def run_in_uml(command: list[str], uml: Path, mem: str, timeout_s: float) -> int:
    if not Path.cwd().is_relative_to(REPO):
        sys.exit(f"vcan: run from inside the work tree {REPO}; only it is writable in the guest")
    for path in (REPO, Path.cwd(), Path(sys.executable)):
        if any(c.isspace() for c in str(path)):
            sys.exit(f"vcan: UML's command line cannot carry a path with spaces: {path}")
    shim = build_shim()
    job = write_job(command)
    with tempfile.TemporaryDirectory(prefix="snakegait-uml-") as uml_dir:
        argv = [
            str(uml),
            f"mem={mem}",
            "root=/dev/root",
            "rootfstype=hostfs",
            "rootflags=/",
            "ro",
            f"uml_dir={uml_dir}",
            f"init={HERE / 'uml_init.sh'}",
            "con0=null,fd:1",
            "con=null",
            "ssl=null",
            "quiet",
            f"SG_WORKDIR={REPO}",
            f"SG_JOB={job}",
            # The base interpreter, not a venv's: it must work before the work tree is mounted.
            f"SG_PYTHON={os.path.realpath(sys.executable)}",
        ]
        env = dict(os.environ, LD_PRELOAD=str(shim), TMPDIR=uml_dir)
        return run_guarded(argv, env, timeout_s)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout", type=float, default=1200.0, help="seconds (default 1200)")
    parser.add_argument("--mem", default="2G", help="UML guest memory (default 2G)")
    parser.add_argument("--force-uml", action="store_true", help="use UML even if vcan0 is here")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="after --")
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the command to run after --")

    if host_has_vcan() and not args.force_uml:
        print("vcan: this host has vcan0; running natively", file=sys.stderr)
        env = dict(os.environ, SNAKEGAIT_VCAN="required", SNAKEGAIT_VCAN_HOST="native")
        return run_guarded(command, env, args.timeout)
    uml = find_uml()
    if uml is not None:
        binary, modules = uml
        print(f"vcan: no AF_CAN here; booting User-Mode Linux ({modules.name})", file=sys.stderr)
        return run_in_uml(command, binary, args.mem, args.timeout)
    print(
        "vcan: neither AF_CAN nor User-Mode Linux here; vcan tests will skip "
        "(apt-get install user-mode-linux kmod, or modprobe vcan)",
        file=sys.stderr,
    )
    return run_guarded(command, dict(os.environ), args.timeout)


if __name__ == "__main__":
    sys.exit(main())
