"""``snakegait-studio``: the workstation command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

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

    train = commands.add_parser(
        "train",
        help="search for a sidewinding gait with PPO",
        description=(
            "Train a PPO policy on the line-following task. Settings come from the robot's "
            "committed config (studio/configs/ROBOT.toml) or --config; DIR gets the config, "
            "checkpoints, the learning curve (CSV + PNG) and the best sidewinding policy."
        ),
    )
    train.add_argument("--robot", required=True, help=f"bundled name ({robots})")
    train.add_argument("--config", type=Path, help="TOML with [env], [ppo], [train] tables")
    train.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    group = train.add_mutually_exclusive_group(required=True)
    group.add_argument("--out", type=Path, help="new, empty output directory")
    group.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR")
    train.add_argument("--total-timesteps", type=int, help="override the config's budget")

    rollout = commands.add_parser(
        "rollout",
        help="record a deterministic rollout of a policy",
        description="Run a trained policy deterministically and write the rollout (.npz).",
    )
    rollout.add_argument("policy", type=Path, help="a policy .zip from `train`")
    rollout.add_argument("--robot", required=True, help=f"bundled name ({robots})")
    rollout.add_argument("--config", type=Path, help="env settings (default: the run's config)")
    rollout.add_argument("--steps", type=int, default=600, help="env steps (default 600 = 30 s)")
    rollout.add_argument("--seed", type=int, default=0)
    rollout.add_argument("--out", type=Path, required=True, help="rollout file to write (.npz)")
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
        elif args.command == "train":
            from studio.train import main_train

            out = args.resume or args.out
            return main_train(
                args.robot,
                out,
                args.config,
                args.seed,
                args.resume is not None,
                args.total_timesteps,
            )
        elif args.command == "rollout":
            from studio.rollout_cli import main_rollout

            return main_rollout(args)
    except (
        SnakegaitError,
        StudioDependencyError,
        FileExistsError,
        FileNotFoundError,
        ValueError,
    ) as exc:
        print(f"snakegait-studio: {exc}", file=sys.stderr)
        return 2
    return 0
