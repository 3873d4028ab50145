#!/usr/bin/env python3
"""Heading hold in worlds the model does not know: a steered gait open-loop and steered.

    .venv/bin/python benchmarks/steering_hold.py [GAIT] [--robot eels] [--draws 10] [--seed 0]
        [--duration 30] [--yaw 15] [--capsules] [--exact-imu] [--pose] [--dead-reckoning on|off]

GAIT is a gait with a steering block (``snakegait-studio steer``; default the committed
``studio/zoo/gaits/eels-smooth-k4h-cma-steer.json``).  Each draw: µ ∈ U(0.8, 1.2), every link's
mass × U(0.9, 1.1), the line fixed in the world at the gait's line + U(−yaw, yaw) degrees (the
robot starts as it always does, so the controller must turn onto it; the operator gives the
line's heading, as ``snakegait-onboard run --heading``), and the IMU's errors at
firmware_sim's defaults (noise, bias walk, latency; seed = draw) unless ``--exact-imu``.  The
steering is the executor's own path (``onboard.steering``) in the studio's replay; no pose
source, no cross-track feedback, unless ``--pose``: line following on firmware_sim's position
source (plant truth, its default noise and latency; the bar is then 0.25 m).
``--travel-from-fixes on|off`` overrides the block's ``travel_from_fixes`` (with ``--pose``, the
travel angle learnt from the fixes).  ``--dead-reckoning on|off`` overrides the block's
``dead_reckoning`` (without fixes, the line held
on a dead-reckoned cross-track instead of on heading alone).  Prints, per draw,
distance along the line and the largest lateral divergence, open-loop (``--no-steer``) and
steered, and the count within the bar.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from firmware_sim.imu import ImuErrors
from firmware_sim.pose import PoseErrors
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.steering import run_on_line
from studio.sim.physics import ModelVariant

DEFAULT_GAIT = (
    Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"
)
BAR = 0.5  # m of lateral divergence the issue asks for, heading hold
POSE_BAR = 0.25  # m, with a pose source


def main() -> None:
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
    args = parser.parse_args()
    robot, gait = load_robot(args.robot), load_gait(args.gait)
    block = gait.steering
    if block is None:
        raise SystemExit(f"{args.gait}: no steering block; make one with snakegait-studio steer")
    if args.dead_reckoning is not None:
        block = block.model_copy(update={"dead_reckoning": args.dead_reckoning == "on"})
    if args.travel_from_fixes is not None:
        block = block.model_copy(update={"travel_from_fixes": args.travel_from_fixes == "on"})
    gait = gait.model_copy(update={"steering": block})
    started = time.perf_counter()
    print(
        f"# {args.gait.name} on {args.robot}, {args.duration:g} s of gait; |u| ≤ {block.u_max:g}, "
        f"kp {block.kp:.3f}, ki {block.ki:.4f}; IMU {'exact' if args.exact_imu else 'defaults'}"
        f"; dead reckoning {'on' if block.dead_reckoning else 'off'}"
        f"; travel angle {'learnt from fixes' if block.travel_from_fixes else 'calibrated'}"
        f"{'; one-link capsules' if args.capsules else ''}"
        f"{'; line following on position fixes' if args.pose else ''}"
    )
    print(
        "| draw | µ | mass × | line ° | open-loop m along / lateral m "
        "| steered m along / lateral m | max |u| |"
    )
    print("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(args.seed)
    steered_lateral, open_lateral, ratios = [], [], []
    for draw in range(args.draws):
        mu, mass = float(rng.uniform(0.8, 1.2)), float(rng.uniform(0.9, 1.1))
        yaw = float(rng.uniform(-args.yaw, args.yaw))
        variant = ModelVariant(
            f"draw{draw}",
            friction=mu,
            mass_scale=mass,
            capsules="link" if args.capsules else "overlap",
        )
        imu = None if args.exact_imu else ImuErrors(seed=draw)
        offset = math.radians(yaw)
        free = run_on_line(gait, robot, False, offset, variant, args.duration)
        pose = PoseErrors(seed=draw) if args.pose else None
        held = run_on_line(gait, robot, True, offset, variant, args.duration, imu=imu, pose=pose)
        open_lateral.append(free.lateral_max)
        steered_lateral.append(held.lateral_max)
        ratios.append(held.distance / max(free.distance, 1e-9))
        print(
            f"| {draw} | {mu:.3f} | {mass:.3f} | {yaw:+.1f} | {free.distance:.2f} / "
            f"{free.lateral_max:.2f} | {held.distance:.2f} / {held.lateral_max:.2f} | "
            f"{held.u_max_used:.3f} |",
            flush=True,
        )
    bar = POSE_BAR if args.pose else BAR
    kept = sum(lateral <= bar for lateral in steered_lateral)
    kept_open = sum(lateral <= bar for lateral in open_lateral)
    print(
        f"steered: {kept} of {args.draws} draws within {bar} m (lateral "
        f"{min(steered_lateral):.2f}–{max(steered_lateral):.2f} m); open-loop {kept_open} of "
        f"{args.draws} ({min(open_lateral):.2f}–{max(open_lateral):.2f} m); steered distance "
        f"{min(ratios):.3f}–{max(ratios):.3f} of open-loop's; {time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
