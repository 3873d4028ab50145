#!/usr/bin/env python3
"""Waypoint following: a steered gait driven round a square of four waypoints on position fixes.

    .venv/bin/python benchmarks/steering_square.py [GAIT] [--robot eels] [--side 5]
        [--turn right|left] [--duration 120] [--seed 0] [--reach 0.5]

GAIT has a steering block (default the committed ``studio/zoo/gaits/eels-smooth-k4h-cma-steer
.json``).  The route: ``--side`` m along the gait's line, then three legs turning ``--turn``
(right: clockwise, the way this EELS gait turns hardest) back to the start; the waypoints in the
frame of the line at arming, as ``snakegait-onboard run --waypoint X,Y`` takes them.  The
replay steers with the executor's own path (``onboard.steering``: each waypoint planned on the
calibration's turning circles, looping round one inside them): firmware_sim's IMU and
position source at their defaults (seed = ``--seed``) through the robot's receivers, nominal
model.  The executor runs a gait no longer than its certificate covers, so a gait certified for
less than ``--duration`` is first certified afresh for that span (a copy, in memory; refused:
exit 2).  Prints each waypoint's closest approach of the chassis origin (plant truth, in route
order: after the previous one's) and when; the issue's bar: each within 0.5 m.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from firmware_sim.imu import ImuErrors
from firmware_sim.pose import PoseErrors
from shared.gaitfile import dump_gait, load_gait, parse_gait
from shared.robot import load_robot
from studio.gaits.certify import certify, periodic_span
from studio.sim.replay import LINE_YAW_OFFSET, SteeringRun, replay_gait

DEFAULT_GAIT = (
    Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"
)
BAR = 0.5  # m: each waypoint reached within this


def square(side: float, turn: str) -> tuple[tuple[float, float], ...]:
    """The route's waypoints, m: along the line, then round to the start."""
    y = -side if turn == "right" else side
    return ((side, 0.0), (side, y), (0.0, y), (0.0, 0.0))


def closest_approaches(
    path: np.ndarray, time_s: np.ndarray, points: np.ndarray
) -> list[tuple[float, float]]:
    """(closest distance m, at s) of ``path`` (time, 2) to each of ``points`` (k, 2) in turn,
    each searched from the previous one's closest instant on."""
    out, start = [], 0
    for point in points:
        distance = np.hypot(*(path[start:] - point).T)
        index = start + int(np.argmin(distance))
        out.append((float(distance[index - start]), float(time_s[index])))
        start = index
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path, nargs="?", default=DEFAULT_GAIT)
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--side", type=float, default=5.0, help="m between waypoints (5)")
    parser.add_argument("--turn", choices=("right", "left"), default="right")
    parser.add_argument("--duration", type=float, default=120.0, help="s of gait (120)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reach", type=float, default=BAR, help="m the steerer counts reached")
    args = parser.parse_args()
    robot, gait = load_robot(args.robot), load_gait(args.gait)
    if gait.steering is None:
        raise SystemExit(f"{args.gait}: no steering block; make one with snakegait-studio steer")
    route = square(args.side, args.turn)
    started = time.perf_counter()
    span = gait.certified_span
    if span is None or span < args.duration:
        print(
            f"# certified for {span or 0:.0f} s of gait: certifying a copy for {args.duration:g} s"
        )
        longer = gait.model_copy(update={"duration": args.duration, "certificate": None})
        if not isinstance(gait.duration, float):
            longer = gait.model_copy(update={"certificate": None})
        certification = certify(
            parse_gait(dump_gait(longer)), robot, periodic_span(longer, args.duration)
        )
        if not certification.passed:
            failed = "; ".join(certification.reasons)
            raise SystemExit(f"{args.gait}: not certified for {args.duration:g} s: {failed}")
        gait = certification.gait
    run = SteeringRun(
        imu=ImuErrors(seed=args.seed), pose=PoseErrors(seed=args.seed), waypoints=route
    )
    replay = replay_gait(gait, robot, duration=args.duration, steering=run)
    origin = replay.chassis_origin[0, :2]
    c, s = math.cos(LINE_YAW_OFFSET), math.sin(LINE_YAW_OFFSET)
    world = np.array([origin + np.array([c * x - s * y, s * x + c * y]) for x, y in route])
    approaches = closest_approaches(replay.chassis_origin[:, :2], replay.time, world)
    print(
        f"# {args.gait.name} on {args.robot}: a {args.side:g} m square turning {args.turn}, "
        f"{args.duration:g} s of gait, IMU and position fixes at firmware_sim's defaults"
    )
    print("| waypoint | x, y m (line frame) | closest approach m | at s |")
    print("|---|---|---|---|")
    for number, ((x, y), (distance, at)) in enumerate(zip(route, approaches, strict=True), 1):
        print(f"| {number} | {x:+.1f}, {y:+.1f} | {distance:.2f} | {at:.1f} |")
    kept = sum(distance <= BAR for distance, _ in approaches)
    print(f"{kept} of {len(route)} waypoints within {BAR} m; {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
