"""``snakegait-studio``: the workstation command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from shared import __version__
from shared.errors import SnakegaitError
from shared.mjcf import build_mjcf
from shared.robot import bundled_robots, describe, load_robot
from studio.extras import StudioDependencyError, require


def build_parser() -> argparse.ArgumentParser:
    robots = ", ".join(bundled_robots())
    parser = argparse.ArgumentParser(
        prog="snakegait-studio",
        description=(
            "Design snake-robot gaits: learn one with PPO in MuJoCo, distil it into a small "
            "formula, certify and sign it. Training, fitting and the demo arrive with later "
            "issues; today the studio shows robots and their MuJoCo models."
        ),
        epilog="Robots are bundled names (" + robots + ") or paths to description .toml files.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    robot = commands.add_parser("robot", help="print a robot's joints, limits and CAN IDs")
    robot.add_argument("robot", help=f"bundled name ({robots}) or a .toml path")

    mjcf = commands.add_parser(
        "mjcf",
        help="print (or check) the MuJoCo model built from a robot description",
        description="Print the MJCF text the studio and firmware_sim load for a robot.",
    )
    mjcf.add_argument("--robot", required=True, help=f"bundled name ({robots}) or a .toml path")
    mjcf.add_argument(
        "--actuator",
        choices=("position", "motor"),
        default="position",
        help="position servos (studio, default) or torque motors (firmware_sim)",
    )
    mjcf.add_argument(
        "--check", action="store_true", help="load it with MuJoCo and print a summary instead"
    )
    return parser


def _mjcf(args: argparse.Namespace) -> None:
    robot = load_robot(args.robot)
    text = build_mjcf(robot, args.actuator)
    if not args.check:
        sys.stdout.write(text)
        return
    mujoco = require("mujoco")
    model = mujoco.MjModel.from_xml_string(text)
    print(
        f"{robot.name}: MuJoCo {mujoco.__version__} loaded {model.nbody - 1} bodies, "
        f"{model.njnt} joints (1 free), {model.nu} {args.actuator} actuators, "
        f"timestep {model.opt.timestep} s"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "robot":
            print(describe(load_robot(args.robot)))
        elif args.command == "mjcf":
            _mjcf(args)
    except (SnakegaitError, StudioDependencyError) as exc:
        print(f"snakegait-studio: {exc}", file=sys.stderr)
        return 2
    return 0
