"""``snakegait-onboard``: the robot-side command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from onboard.verify import verify_gait_file
from shared import __version__
from shared.errors import SnakegaitError
from shared.robot import bundled_robots, describe, load_robot


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakegait-onboard",
        description=(
            "Run certified, signed snakegait gaits on the robot over SocketCAN. `verify` checks "
            "a gait file the way `run` will before anything reaches the bus; `robot` shows the "
            "description the daemon drives. The executor (`run`) is still to come."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    verify = commands.add_parser(
        "verify",
        help="check that a gait is signed, certified and safe for this robot",
        description=(
            "Verify GAIT against GAIT.minisig and the trusted keys in --keys, parse it, match "
            "its robot and description hash, and re-derive its bounds against the robot's "
            "limits. Prints the gait id, form, K and bounds; on any failure one line and exit 2."
        ),
    )
    verify.add_argument("gait", type=Path, help="gait .json (its .minisig beside it)")
    verify.add_argument("--keys", type=Path, required=True, help="directory of trusted *.pub")
    verify.add_argument(
        "--robot", required=True, help=f"bundled name ({', '.join(bundled_robots())}) or a .toml"
    )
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
        elif args.command == "verify":
            report = verify_gait_file(args.gait, args.keys, load_robot(args.robot))
            print(report.summary())
    except SnakegaitError as exc:
        print(f"snakegait-onboard: {exc}", file=sys.stderr)
        return 2
    return 0
