"""``snakegait-fwsim``: simulated actuators on a CAN bus."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from shared import __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakegait-fwsim",
        description=(
            "Simulated MIT-protocol actuator firmware (one node per joint) on a python-can bus, "
            "with an ideal or a MuJoCo plant and fault injection. The simulator itself arrives "
            "with the firmware_sim issue."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    build_parser().parse_args(argv)
    build_parser().print_help()
    return 0
