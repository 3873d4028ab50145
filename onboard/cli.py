"""``snakegait-onboard``: the robot-side command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from shared import __version__
from shared.errors import SnakegaitError
from shared.robot import bundled_robots, describe, load_robot


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakegait-onboard",
        description=(
            "Run certified, signed snakegait gaits on the robot over SocketCAN. "
            "The executor and `verify` arrive with the onboard issue; `robot` shows the "
            "description the daemon will drive."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    robot = commands.add_parser(
        "robot",
        help="print a robot description's joints, limits and CAN IDs",
        description="Print the joint table of a robot description (bundled name or TOML path).",
    )
    robot.add_argument(
        "robot", help=f"bundled name ({', '.join(bundled_robots())}) or a path to a .toml"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "robot":
            print(describe(load_robot(args.robot)))
    except SnakegaitError as exc:
        print(f"snakegait-onboard: {exc}", file=sys.stderr)
        return 2
    return 0
