"""``snakegait-studio retime``: a gait at the same rate, faster or slower, certified and written."""

from __future__ import annotations

import argparse
from pathlib import Path

from shared.gaitfile import load_gait, save_gait
from shared.robot import load_robot
from studio.cli.args import add_robot
from studio.cli.gait import certify_or_raise
from studio.errors import ConfigError
from studio.gaits.certify import certify
from studio.gaits.retime import MAX_FACTOR, MIN_FACTOR, SCALED, retimed


def add_retime_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    retime = commands.add_parser(
        "retime",
        help="a gait at the same rate bound, every frequency × K and amplitude ÷ K, certified",
        description=(
            "Retimes GAIT: every sine's frequency × K and amplitude ÷ K, so each joint's proved "
            "rate bound stays what it was while the gait swings less and faster (K > 1) or more "
            "and slower (K < 1); sines whose acceleration or reach then passes a limit are "
            "scaled back, the ramps are sized afresh. The result is another formula: it is "
            "certified (exit 2 with the reasons when it is not) and written without a steering "
            "block (give it one with `steer`). With --scan, each factor is retimed and "
            "certified in turn and a table of their replays is printed, nothing written."
        ),
        epilog=(
            "example: snakegait-studio retime studio/zoo/gaits/eels-smooth-k2h-ff.json "
            "--robot eels --scan 1 1.1 1.2 1.25 1.3"
        ),
    )
    retime.add_argument("gait", type=Path, help="a fourier gait .json")
    add_robot(retime)
    group = retime.add_mutually_exclusive_group(required=True)
    group.add_argument("--factor", type=float, help=f"K, within [{MIN_FACTOR:g}, {MAX_FACTOR:g}]")
    group.add_argument(
        "--scan", type=float, nargs="+", metavar="K", help="factors to compare; writes nothing"
    )
    retime.add_argument(
        "--shift",
        type=float,
        default=0.0,
        metavar="S",
        help=(
            "start the retimed formula S s on in its own time (every phase + 2π·f·S), so its "
            "ramp-in begins at another point of its cycle (default 0); a gait with two cycles "
            "can settle into one by it"
        ),
    )
    retime.add_argument("--out", type=Path, help="where to write (default: GAIT-xK[-sS].json)")
    retime.add_argument(
        "--replay-duration",
        type=float,
        help="s of a periodic gait replayed (default 30), as `certify`",
    )


def main_retime(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    gait = load_gait(args.gait)
    if args.scan:
        if args.out is not None:
            raise ConfigError("--scan writes nothing: give --factor to write a gait")
        started = f", started {args.shift:g} s on" if args.shift else ""
        print(
            f"retime {gait.gait_id} on {robot.name}: {len(args.scan)} factors{started}, "
            "each certified"
        )
        print("| factor | ramp-in, s | scaled joints | replay m | m/s | lateral m | certified |")
        print("|---|---|---|---|---|---|---|")
        for factor in args.scan:
            candidate, scale = retimed(gait, robot, factor, args.shift)
            result = certify(candidate, robot, replay_duration=args.replay_duration)
            m = result.metrics
            replay = (
                "— | — | —"
                if m is None
                else f"{m.distance:.2f} | {m.speed:.3f} | {m.lateral_divergence:.2f}"
            )
            verdict = "yes" if result.passed else "no: " + result.reasons[0]
            scaled = int((scale < SCALED).sum())
            print(
                f"| {factor:g} | {candidate.ramp_in:.1f} | {scaled} | {replay} | {verdict} |",
                flush=True,
            )
        return 0
    shifted = f"-s{args.shift:g}" if args.shift else ""
    out = args.out or args.gait.with_name(f"{args.gait.stem}-x{args.factor:g}{shifted}.json")
    if out.exists():
        raise ConfigError(f"{out} exists; give another --out or remove it")
    candidate, scale = retimed(gait, robot, args.factor, args.shift)
    print(f"{candidate.gait_id}: ramp-in {candidate.ramp_in:.1f} s; certifying …")
    save_gait(certify_or_raise(candidate, robot, args.replay_duration).gait, out)
    print(f"wrote {out} (certified; steer it: snakegait-studio steer {out} --robot {robot.name})")
    return 0
