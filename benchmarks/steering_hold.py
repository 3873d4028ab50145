#!/usr/bin/env python3
"""Heading hold in worlds the model does not know: a formula open-loop and steered, side by side.

    .venv/bin/python benchmarks/steering_hold.py [GAIT] [--robot eels] [--draws 10] [--seed 0]
        [--kp 2.0] [--ki 0.0] [--u-max 0.2] [--u-rate 0.2] [--duration 30] [--capsules]

Each draw: µ ∈ U(0.8, 1.2), every link's mass × U(0.9, 1.1), and the line fixed in the world at
the nominal line's direction + U(−15°, 15°) (``--yaw``; the robot starts along world x, so the
controller must turn onto it).  The steering is ``onboard.steering``'s amplitude taper and heading
controller, the heading the virtual chassis's plus the gait's travel angle measured once on the
nominal model (``studio.gaits.steering``); no pose source, no cross-track feedback.  Prints, per
draw, distance along the line and the largest lateral divergence, open-loop and steered.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from onboard.steering import SteeringGains
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.steering import run_on_line, travel_angle
from studio.sim.physics import ModelVariant
from studio.sim.replay import LINE_YAW_OFFSET

DEFAULT_GAIT = Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path, nargs="?", default=DEFAULT_GAIT)
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--draws", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--kp", type=float, default=2.0, help="u per rad of heading error")
    parser.add_argument("--ki", type=float, default=0.0, help="u per rad·s")
    parser.add_argument("--u-max", type=float, default=0.2)
    parser.add_argument("--u-rate", type=float, default=0.2, help="|u̇| bound, 1/s")
    parser.add_argument("--period", type=float, default=2.0, help="s the error is averaged over")
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait")
    parser.add_argument("--capsules", action="store_true", help="one-link-long capsules too")
    parser.add_argument(
        "--yaw", type=float, default=15.0, help="° the line's draw spans either side (default 15)"
    )
    args = parser.parse_args()
    robot, gait = load_robot(args.robot), load_gait(args.gait)
    gains = SteeringGains(args.kp, args.ki, args.u_max, args.u_rate, args.period)
    started = time.perf_counter()
    alpha = travel_angle(gait, robot, args.duration)
    print(
        f"# {args.gait.name} on {args.robot}, {args.duration:g} s of gait; travel angle "
        f"{math.degrees(alpha):+.1f}° from the chassis axis; gains kp {args.kp:g}, ki {args.ki:g}, "
        f"|u| ≤ {args.u_max:g}, |u̇| ≤ {args.u_rate:g}/s, period {args.period:g} s"
    )
    print(
        "| draw | µ | mass × | line yaw ° | open-loop m along / lateral m "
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
        line = LINE_YAW_OFFSET + math.radians(yaw)
        free = run_on_line(gait, robot, None, alpha, line, variant, args.duration)
        held = run_on_line(gait, robot, gains, alpha, line, variant, args.duration)
        open_lateral.append(free.lateral_max)
        steered_lateral.append(held.lateral_max)
        ratios.append(held.distance / max(free.distance, 1e-9))
        print(
            f"| {draw} | {mu:.3f} | {mass:.3f} | {yaw:+.1f} | {free.distance:.2f} / "
            f"{free.lateral_max:.2f} | {held.distance:.2f} / {held.lateral_max:.2f} | "
            f"{held.u_max_used:.3f} |",
            flush=True,
        )
    kept = sum(lateral <= 0.5 for lateral in steered_lateral)
    print(
        f"steered: {kept} of {args.draws} draws within 0.5 m (lateral {min(steered_lateral):.2f}–"
        f"{max(steered_lateral):.2f} m; open-loop {min(open_lateral):.2f}–"
        f"{max(open_lateral):.2f} m); distance {min(ratios):.3f}–{max(ratios):.3f} of open-loop's; "
        f"{time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
