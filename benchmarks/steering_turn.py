#!/usr/bin/env python3
"""A commanded heading change: how long a steered gait takes to turn ±90° and settle within 5°.

    .venv/bin/python benchmarks/steering_turn.py [GAIT] [--robot eels] [--change 90]
        [--at 5] [--settle 5] [--duration 40]

GAIT has a steering block (default the committed ``studio/zoo/gaits/eels-smooth-k4h-cma-steer
.json``).  The replay holds the gait's line, then ``--at`` s into RUNNING the reference turns by
±``--change`` degrees (``onboard.steering.Steerer.turn``, the executor's path), on the nominal
model and at µ 0.8 and 1.2, the IMU at firmware_sim's defaults.  Time to turn: from the command
until the controller's heading error is within ``--settle`` degrees and stays there to the
end.  The issue's bar: 90° within 5° in ≤ 20 s, no fault (a replay has no faults; its guard
clamps are printed).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from firmware_sim.imu import ImuErrors
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.sim.physics import ModelVariant
from studio.sim.replay import SteeringRun, replay_gait

DEFAULT_GAIT = (
    Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"
)


def settle_time(time: np.ndarray, error: np.ndarray, since: float, within: float) -> float:
    """s from ``since`` until |error| ≤ ``within`` for good (inf if it never settles)."""
    after = time >= since
    outside = np.flatnonzero(after & ~(np.abs(error) <= within))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    return math.inf if last + 1 >= time.size else float(time[last + 1] - since)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path, nargs="?", default=DEFAULT_GAIT)
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--change", type=float, default=90.0, help="° of heading change")
    parser.add_argument("--at", type=float, default=5.0, help="s into RUNNING it is commanded")
    parser.add_argument("--settle", type=float, default=5.0, help="° it must settle within")
    parser.add_argument("--duration", type=float, default=40.0, help="s of gait")
    args = parser.parse_args()
    robot, gait = load_robot(args.robot), load_gait(args.gait)
    if gait.steering is None:
        raise SystemExit(f"{args.gait}: no steering block")
    gait = gait.model_copy(update={"duration": args.duration})
    at = gait.ramp_in + args.at
    print(
        f"# {args.gait.name}: heading change ±{args.change:g}° commanded {args.at:g} s into "
        f"RUNNING, settled within {args.settle:g}°; IMU defaults"
    )
    print("| world | change ° | time to turn s | max |u| | guard clamps |")
    print("|---|---|---|---|---|")
    times = []
    for name, variant in (
        ("nominal", None),
        ("µ 0.8", ModelVariant("mu0.8", friction=0.8)),
        ("µ 1.2", ModelVariant("mu1.2", friction=1.2)),
    ):
        for sign in (1.0, -1.0):
            run = SteeringRun(turn=(at, math.radians(sign * args.change)), imu=ImuErrors())
            replay = replay_gait(gait, robot, variant=variant, steering=run)
            if replay.heading_error is None or replay.steering is None:
                raise SystemExit("the replay did not steer")
            running = replay.phase != "RAMP_OUT"
            took = settle_time(
                replay.time[running],
                replay.heading_error[running],
                at,
                math.radians(args.settle),
            )
            times.append(took)
            print(
                f"| {name} | {sign * args.change:+.0f} | {took:.1f} | "
                f"{np.abs(replay.steering).max():.3f} | {replay.guard_clamps} |",
                flush=True,
            )
    within = sum(t <= 20.0 for t in times)
    print(f"{within} of {len(times)} turns settled within {args.settle:g}° in ≤ 20 s")


if __name__ == "__main__":
    main()
