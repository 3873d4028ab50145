#!/usr/bin/env python3
"""Heading hold in worlds the model does not know: a steered gait open-loop and steered.

    .venv/bin/python benchmarks/steering_hold.py [GAIT] [--robot eels] [--draws 10] [--seed 0]
        [--duration 30] [--yaw 15] [--capsules] [--exact-imu] [--pose] [--dead-reckoning on|off]
        [--lookahead M] [--fix-time-constant S] [--start GAIT …]

GAIT is a gait with a steering block (``snakegait-studio steer``; default the committed
``studio/zoo/gaits/eels-smooth-k4h-cma-steer.json``).  Each draw: µ ∈ U(0.8, 1.2), every link's
mass × U(0.9, 1.1), the line fixed in the world at the gait's line + U(−yaw, yaw) degrees (the
robot starts as it always does, so the controller must turn onto it; the operator gives the
line's heading, as ``snakegait-onboard run --heading``), and the IMU's errors at
firmware_sim's defaults (noise, bias walk, latency; seed = draw) unless ``--exact-imu``.  The
steering is the executor's own path (``onboard.steering``) in the studio's replay; no pose
source, no cross-track feedback, unless ``--pose``: line following on firmware_sim's position
source (plant truth, its default noise and latency; the bar is then 0.25 m).
The issue's bar also asks for the distance along the line **over the policy's span from rest**
to be ≥ 0.9 of the policy's: the reference is the policy the gait was distilled from (the zoo
run whose ``policy.zip`` has the gait's ``provenance.policy_hash``, or ``--policy DIR``), its
``metrics.json`` distance over its ``steps`` at its config's ``policy_rate_hz`` (the nominal
world), against the steered replay's distance that many seconds after arming.
``--travel-from-fixes on|off`` overrides the block's ``travel_from_fixes`` (with ``--pose``, the
travel angle learnt from the fixes).  ``--dead-reckoning on|off`` overrides the block's
``dead_reckoning`` (without fixes, the line held on a dead-reckoned cross-track instead of on
heading alone).  ``--lookahead M`` overrides the block's ``lookahead`` (m: the cross-track,
fixed or reckoned, turns the reference by atan(cross-track / M), so M over the speed is the
outer loop's time constant).  ``--fix-time-constant S`` overrides the block's
``fix_time_constant`` (with ``--pose``: the fixes pull the dead-reckoned position toward them
over S s instead of replacing it).  ``--start GAIT`` (repeatable) gives other starts of the same
motion, as ``snakegait-onboard run --start`` does (``snakegait-studio steer --mirror``: the
mirror image, whose ramp-in turns the body the other way): each draw runs the one
``onboard.steering.choose_start`` picks for its line, named in a last column.  Prints, per
draw, distance along the line and the largest lateral divergence, open-loop (``--no-steer``)
and steered, the steered run's lateral offset at its end (what the bar's peak does not show: an
offset gathered turning onto the line and never won back), and the count within the bar.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from firmware_sim.imu import ImuErrors
from firmware_sim.pose import PoseErrors
from onboard.steering import choose_start
from shared.errors import one_line
from shared.gaitfile import GaitFile, Steering, load_gait
from shared.robot import load_robot
from studio.gaits.steered_score import BAR_DISTANCE, BAR_LATERAL, policy_reference
from studio.sim.line import distance_at, run_on_line
from studio.sim.physics import drawn_variant

DEFAULT_GAIT = (
    Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"
)
BAR = BAR_LATERAL  # m of lateral divergence the issue asks for, heading hold (one definition)
POSE_BAR = 0.25  # m, with a pose source
DISTANCE_BAR = BAR_DISTANCE  # of the policy's distance over its span from rest


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path, nargs="?", default=DEFAULT_GAIT)
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--draws", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait")
    parser.add_argument("--capsules", action="store_true", help="one-link-long capsules")
    parser.add_argument(
        "--yaw", type=float, default=15.0, help="° the line's draw spans either side (default 15)"
    )
    parser.add_argument("--exact-imu", action="store_true", help="no IMU errors")
    parser.add_argument("--pose", action="store_true", help="follow the line on position fixes")
    parser.add_argument(
        "--dead-reckoning",
        choices=("on", "off"),
        help="override the block's dead_reckoning (default: as the gait says)",
    )
    parser.add_argument(
        "--travel-from-fixes",
        choices=("on", "off"),
        help="override the block's travel_from_fixes (with --pose: learn the travel angle)",
    )
    parser.add_argument(
        "--lookahead",
        type=float,
        metavar="M",
        help="override the block's lookahead, m (the cross-track turns the reference by "
        "atan(cross-track / M)); default: as the gait says",
    )
    parser.add_argument(
        "--fix-time-constant",
        type=float,
        metavar="S",
        help="override the block's fix_time_constant, s (with --pose: the fixes correct the "
        "dead-reckoned position over S; 0: each fix as it is); default: as the gait says",
    )
    parser.add_argument(
        "--policy",
        type=Path,
        help="zoo run of the policy for the distance bar (default: the gait's own, by its hash)",
    )
    parser.add_argument(
        "--start",
        type=Path,
        action="append",
        default=[],
        metavar="GAIT",
        help="another start of the same motion (snakegait-onboard run --start): each draw runs "
        "the start onboard.steering.choose_start picks for its line, open-loop and steered",
    )
    return parser


def _steered_gait(args: argparse.Namespace, path: Path | None = None) -> tuple[GaitFile, Steering]:
    """The gait (``path``, default GAIT) with its steering block, the command line's overrides
    applied, and the block."""
    path = path or args.gait
    gait = load_gait(path)
    block = gait.steering
    if block is None:
        raise SystemExit(f"{path}: no steering block; make one with snakegait-studio steer")
    if args.start and block.start_error is None:
        raise SystemExit(f"{path}: no start_error to choose a start by; steer it afresh")
    if args.dead_reckoning is not None:
        block = block.model_copy(update={"dead_reckoning": args.dead_reckoning == "on"})
    if args.travel_from_fixes is not None:
        block = block.model_copy(update={"travel_from_fixes": args.travel_from_fixes == "on"})
    if args.fix_time_constant is not None:
        if not (math.isfinite(args.fix_time_constant) and args.fix_time_constant >= 0):
            raise SystemExit(f"--fix-time-constant must be ≥ 0 s, got {args.fix_time_constant}")
        if args.fix_time_constant > 0 and not (block.dead_reckoning and block.calibration):
            raise SystemExit(f"{path}: --fix-time-constant needs dead reckoning and a calibration")
        block = block.model_copy(update={"fix_time_constant": args.fix_time_constant})
    if args.lookahead is not None:
        if not (math.isfinite(args.lookahead) and args.lookahead > 0):
            raise SystemExit(f"--lookahead must be > 0 m, got {args.lookahead}")
        block = block.model_copy(update={"lookahead": args.lookahead})
    try:  # the overrides together must still make a block the schema accepts
        block = Steering.model_validate(block.model_dump())
    except ValidationError as exc:
        raise SystemExit(one_line(f"{path}, with the overrides", exc)) from exc
    return gait.model_copy(update={"steering": block}), block


def main() -> None:
    args = _parser().parse_args()
    robot = load_robot(args.robot)
    steered = [_steered_gait(args), *(_steered_gait(args, path) for path in args.start)]
    (gait, block), starts = steered[0], [g for g, _ in steered]
    names = [args.gait.name, *(path.name for path in args.start)]
    start_errors = [b.start_error or 0.0 for _, b in steered]  # all measured when --start
    reference = policy_reference(gait.provenance.policy_hash, args.policy)
    started = time.perf_counter()
    print(
        f"# {args.gait.name} on {args.robot}, {args.duration:g} s of gait; |u| ≤ {block.u_max:g}, "
        f"kp {block.kp:.3f}, ki {block.ki:.4f}; IMU {'exact' if args.exact_imu else 'defaults'}"
        f"; dead reckoning {'on' if block.dead_reckoning else 'off'}"
        f", lookahead {block.lookahead:g} m"
        f", fixes {f'blended over {tau:g} s' if (tau := block.fix_time_constant) else 'as given'}"
        f"; travel angle {'learnt from fixes' if block.travel_from_fixes else 'calibrated'}"
        f"{'; one-link capsules' if args.capsules else ''}"
        f"{'; line following on position fixes' if args.pose else ''}"
    )
    if args.start:
        listed = ", ".join(
            f"{name} (start_error {math.degrees(error):+.1f}°)"
            for name, error in zip(names, start_errors, strict=True)
        )
        print(
            f"# starts, one chosen per draw by its line (onboard.steering.choose_start): {listed}"
        )
    if reference is None:
        print("# no policy to compare the distance with (give --policy)")
    else:
        print(
            f"# the policy: zoo/{reference.name}, {reference.distance:.2f} m in "
            f"{reference.span:g} s from "
            f"rest (nominal world); the bar: ≥ {DISTANCE_BAR} of it in that span"
        )
    print(
        "| draw | µ | mass × | line ° | open-loop m along / lateral m "
        "| steered m along / lateral m | steered lateral at the end, m | max |u| "
        "| steered in the policy's span / policy's |" + (" start |" if args.start else "")
    )
    print("|---|---|---|---|---|---|---|---|---|" + ("---|" if args.start else ""))
    rng = np.random.default_rng(args.seed)
    steered_lateral, open_lateral, ratios, ends = [], [], [], []
    policy_ratios: list[float] = []
    for draw in range(args.draws):
        variant = drawn_variant(rng, f"draw{draw}", "link" if args.capsules else "overlap")
        mu, mass = variant.friction, variant.mass_scale
        yaw = float(rng.uniform(-args.yaw, args.yaw))
        imu = None if args.exact_imu else ImuErrors(seed=draw)
        offset = math.radians(yaw)
        chosen = choose_start(start_errors, offset) if args.start else 0
        run = starts[chosen]
        free = run_on_line(run, robot, False, offset, variant, args.duration)
        pose = PoseErrors(seed=draw) if args.pose else None
        held = run_on_line(run, robot, True, offset, variant, args.duration, imu=imu, pose=pose)
        open_lateral.append(free.lateral_max)
        steered_lateral.append(held.lateral_max)
        ends.append(abs(held.lateral_final))
        if free.distance > 0:  # an open-loop run that went backwards along the line has none
            ratios.append(held.distance / free.distance)
        span = "—"
        if reference is not None:
            along = distance_at(held.replay, offset, reference.span)
            policy_ratios.append(along / reference.distance)
            span = f"{policy_ratios[-1]:.3f}"
        print(
            f"| {draw} | {mu:.3f} | {mass:.3f} | {yaw:+.1f} | {free.distance:.2f} / "
            f"{free.lateral_max:.2f} | {held.distance:.2f} / {held.lateral_max:.2f} | "
            f"{held.lateral_final:+.2f} | {held.u_max_used:.3f} | {span} |"
            f"{f' {names[chosen]} |' if args.start else ''}",
            flush=True,
        )
    bar = POSE_BAR if args.pose else BAR
    kept = sum(lateral <= bar for lateral in steered_lateral)
    kept_open = sum(lateral <= bar for lateral in open_lateral)
    print(
        f"steered: {kept} of {args.draws} draws within {bar} m (lateral "
        f"{min(steered_lateral):.2f}–{max(steered_lateral):.2f} m); open-loop {kept_open} of "
        f"{args.draws} ({min(open_lateral):.2f}–{max(open_lateral):.2f} m); steered distance "
        f"{f'{min(ratios):.3f}–{max(ratios):.3f}' if ratios else '—'} of open-loop's (where it "
        f"went forward, {len(ratios)} of {args.draws}); steered |lateral| at the end "
        f"{min(ends):.2f}–{max(ends):.2f} m; {time.perf_counter() - started:.0f} s"
    )
    if policy_ratios:
        both = sum(
            lateral <= bar and ratio >= DISTANCE_BAR
            for lateral, ratio in zip(steered_lateral, policy_ratios, strict=True)
        )
        print(
            f"distance in the policy's {reference.span:g} s: {min(policy_ratios):.3f}–"
            f"{max(policy_ratios):.3f} of its {reference.distance:.2f} m; within {bar} m and ≥ "
            f"{DISTANCE_BAR} of its distance (the whole bar): {both} of {args.draws}"
        )


if __name__ == "__main__":
    main()
