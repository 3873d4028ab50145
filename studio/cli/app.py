"""``snakegait-studio``: the workstation command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from shared import __version__
from shared.errors import SnakegaitError, printable
from shared.mjcf import build_mjcf
from shared.robot import describe, load_robot
from studio.cli.args import add_formula, add_robot, robots_text


def add_demo_command(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
) -> None:
    demo = commands.add_parser(
        "demo",
        help="the whole path: rollout → distill → signed gait run over CAN (about a minute)",
        description=(
            "Roll out the committed policy (or the hand-made gait), distil it with a demo key, "
            "start firmware_sim with the MuJoCo plant, run the signed gait with "
            "snakegait-onboard over CAN, and compare the bus run with the studio's replay."
        ),
    )
    add_robot(demo, default="eels")
    demo.add_argument(
        "--policy",
        help="policy .zip, or `handmade` (default: the first of the robot's committed zoo "
        "policies, zoo/ROBOT-smooth, zoo/ROBOT then zoo/ROBOT-residual, that distils "
        "into a certifiable gait, else the hand-made gait)",
    )
    demo.add_argument(
        "--gait",
        type=Path,
        help="a certified gait file to run as it is, instead of distilling a policy (it is "
        "signed with the demo key; e.g. studio/zoo/gaits/eels-smooth-k4h-cma.json)",
    )
    add_formula(demo)
    demo.add_argument("--duration", type=float, default=20.0, help="s of gait on the bus (20)")
    demo.add_argument("--out", type=Path, help="output folder (default: a new ./demo-* folder)")
    demo.add_argument(
        "--no-steer",
        dest="steer",
        action="store_false",
        help="run the formula open-loop (by default it gets a steering block and holds its "
        "line on firmware_sim's IMU)",
    )


def build_parser() -> argparse.ArgumentParser:
    robots = robots_text()
    parser = argparse.ArgumentParser(
        prog="snakegait-studio",
        description=(
            "Design snake-robot gaits: learn one with PPO in MuJoCo (train, rollout), distil it "
            "into a small formula (fit), prove it safe (certify), sign it (keygen, sign), or all "
            "three at once (distill); improve a gait by direct search in the certified space "
            "(search). `demo` runs the whole path and executes the signed gait "
            "over CAN with the onboard daemon against simulated actuators; `view` writes any "
            "run as a rerun recording."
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
    add_robot(mjcf)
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
            "Train a PPO policy on the line-following task. Settings come from an experiment "
            "(studio/configs/NAME.toml, for any robot, with [robots.ROBOT.*] overrides) or a "
            "--config file; DIR gets the resolved config, "
            "checkpoints, the learning curve (CSV + PNG) and the best sidewinding policy. "
            "Fine-tuning stages start from a saved policy ([train] init_policy, e.g. "
            "--config straight); [train] vec_env = 'blocks' steps the envs on every core "
            "with the same numbers as one process ('batch': every copy as one numpy batch, "
            "the physics of all of them in one native call on every core; fastest with many "
            "copies, e.g. [ppo] n_envs = 64). Many seeds at once: see `sweep`."
        ),
    )
    add_robot(
        train, required=False, bundled_only=True, note="with --resume, default: the run's own"
    )
    train.add_argument(
        "--config",
        help="an experiment of studio/configs by name (default, warmstart, straight, smooth, ...; "
        "default: default) or a .toml path with [env], [ppo], [train] tables",
    )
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
    rollout.add_argument(
        "policy",
        type=Path,
        help="a policy .zip from `train`, or `handmade`: the hand-made gait, ramped in from rest",
    )
    add_robot(rollout, bundled_only=True)
    rollout.add_argument("--config", type=Path, help="env settings (default: the run's config)")
    rollout.add_argument("--steps", type=int, default=600, help="env steps (default 600 = 30 s)")
    rollout.add_argument("--seed", type=int, default=0)
    rollout.add_argument("--out", type=Path, required=True, help="rollout file to write (.npz)")

    view = commands.add_parser(
        "view",
        help="write a run as a rerun recording (.rrd), optionally open the viewer",
        description=(
            "RUN is a rollout (.npz), an onboard log directory (can.log + events.jsonl; give "
            "--robot) or a demo output folder. Writes the 3-D body, chassis, line, joint plots "
            "and events into OUT with a default layout."
        ),
    )
    view.add_argument("run", type=Path)
    view.add_argument("--out", type=Path, required=True, help="recording to write (.rrd)")
    add_robot(view, required=False, note="the robot of an onboard log directory")
    view.add_argument("--spawn", action="store_true", help="open the rerun viewer on it")

    report = commands.add_parser(
        "report",
        help="regenerate the paper's comparison as DIR/REPORT.md with figures (4-5 min on 2 cores)",
        description=(
            "Roll out the committed zoo policies, distil them (FFT top-K, harmonic K, LSR), "
            "run annealed chain fitting, certify and replay every gait beside the committed "
            "tuned-serpentoid, CMA-ES and hand-made gaits, the K ablation, every certified gait "
            "on perturbed models (friction, capsule shape, mass, PD gains), and write "
            "DIR/REPORT.md with PNG figures. Every number is measured by this run or comes from "
            "an artefact whose SHA-256 the report prints."
        ),
    )
    report.add_argument("--out", type=Path, required=True, help="folder to write (made if new)")
    report.add_argument(
        "--quick", action="store_true", help="a reduced configuration (about a minute): a smoke run"
    )
    report.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    report.add_argument(
        "--cases",
        type=Path,
        help="a cases .toml: which robots, policies and gaits to compare (default the report's "
        "own, studio/view/report/cases.toml; copy it to change the rows)",
    )
    report.add_argument(
        "--address",
        help="run the jobs on Ray instead: 'local' or a cluster's head (HOST:6379); needs "
        "pip install 'snakegait[cluster]' (docs/cluster.md)",
    )

    from studio.cli.gait import add_commands

    add_commands(commands)
    from studio.cli.retime import add_retime_command
    from studio.cli.steer import add_steer_command

    add_steer_command(commands)
    add_retime_command(commands)
    from studio.cli.sweep import add_sweep_command

    add_sweep_command(commands)
    add_demo_command(commands)
    return parser


def _mjcf(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    text = build_mjcf(robot, args.actuator)
    if not args.check:
        sys.stdout.write(text)
        return 0
    import mujoco

    model = mujoco.MjModel.from_xml_string(text)
    print(
        f"{robot.name}: MuJoCo {mujoco.__version__} loaded {model.nbody - 1} bodies, "
        f"{model.njnt} joints (1 free), {model.nu} {args.actuator} actuators, "
        f"timestep {model.opt.timestep} s"
    )
    return 0


def _robot(args: argparse.Namespace) -> int:
    print(describe(load_robot(args.robot)))
    return 0


def _train(args: argparse.Namespace) -> int:
    from studio.cli.train import main_train

    out = args.resume or args.out
    if args.robot is None and args.resume is None:
        raise SystemExit("snakegait-studio train: --robot is needed for a new run (--out)")
    return main_train(
        args.robot, out, args.config, args.seed, args.resume is not None, args.total_timesteps
    )


def _rollout(args: argparse.Namespace) -> int:
    from studio.cli.rollout import main_rollout

    return main_rollout(args.robot, args.policy, args.out, args.config, args.seed, args.steps)


def _gait(args: argparse.Namespace) -> int:
    from studio.cli.gait import main_gait

    return main_gait(args)


def _view(args: argparse.Namespace) -> int:
    from studio.cli.view import main_view

    return main_view(args.run, args.out, args.robot, args.spawn)


def _report(args: argparse.Namespace) -> int:
    from studio.cli.report import main_report

    if (args.out / "REPORT.md").exists():
        raise FileExistsError(f"{args.out / 'REPORT.md'} exists; give a new --out or remove it")
    return main_report(args.out, args.quick, args.workers, args.address, args.cases)


def _sweep(args: argparse.Namespace) -> int:
    from studio.cli.sweep import main_sweep

    return main_sweep(args)


def _steer(args: argparse.Namespace) -> int:
    from studio.cli.steer import main_steer

    return main_steer(args)


def _retime(args: argparse.Namespace) -> int:
    from studio.cli.retime import main_retime

    return main_retime(args)


def _demo(args: argparse.Namespace) -> int:
    from studio.cli.demo import main_demo

    return main_demo(args)


HANDLERS = {
    "robot": _robot,
    "mjcf": _mjcf,
    "train": _train,
    "rollout": _rollout,
    "fit": _gait,
    "certify": _gait,
    "keygen": _gait,
    "sign": _gait,
    "distill": _gait,
    "search": _gait,
    "tune": _gait,
    "steer": _steer,
    "retime": _retime,
    "sweep": _sweep,
    "demo": _demo,
    "view": _view,
    "report": _report,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return HANDLERS[args.command](args)
    # Refusals only (studio.errors, the contracts' errors, StudioDependencyError, DivergenceError)
    # and the operating system's word on a file: one line, exit 2.  Anything else is a bug and
    # shows its traceback (exit 1), however much it looks like a ValueError.
    except (SnakegaitError, OSError) as exc:
        print(f"snakegait-studio: {printable(str(exc))}", file=sys.stderr)
        return 2
