#!/usr/bin/env python3
"""Runs stopped anywhere: does each gait's ramp-out track from wherever a stop finds the run?

    .venv/bin/python benchmarks/stop_anywhere.py GAIT [GAIT …] [--stops 20] [--seed 0]
        [--ramp-out S] [--drawn]

The executor ramps out from wherever a stop (SIGTERM, a stop command) finds the run, at the next
cycle; certification checks seven such stops besides its replay's end
(``studio.gaits.certify.stop_checks``).  This samples more: for each GAIT (its robot from the
file), ``--stops`` instants drawn uniformly from its certified span (seeded), each a replay of
that much gait, nominal model, steered closed-loop on the gait's line when it steers (as the
certificate's replay); per gait the ramp-outs' sustained tracking error (the executor's guard:
its cycle count in a row) against certification's share of the fault limit and the fault limit
itself, and the worst sustained error outside the ramp-outs.  ``--ramp-out S`` replays every
GAIT with that ramp-out instead of its own (its span then what the certificate's replay leaves
besides the ramps).  ``--drawn``: each stop in a world the model does not know instead of the
nominal one (``studio.sim.physics.drawn_variant``: µ ∈ U(0.8, 1.2), link masses × U(0.9, 1.1),
from the same seed).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.certify import TRACKING_SHARE, sustained_tracking_error
from studio.sim.physics import drawn_variant
from studio.sim.replay import SteeringRun, replay_gait


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gaits", type=Path, nargs="+", metavar="GAIT")
    parser.add_argument("--stops", type=int, default=20, help="random stops per gait (20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ramp-out", type=float, metavar="S", help="replace each ramp-out, s")
    parser.add_argument(
        "--drawn", action="store_true", help="each stop in a drawn world (µ, link masses)"
    )
    args = parser.parse_args()
    if args.stops < 1:
        raise SystemExit(f"--stops must be ≥ 1, got {args.stops}")
    if args.ramp_out is not None and not (math.isfinite(args.ramp_out) and args.ramp_out > 0):
        raise SystemExit(f"--ramp-out must be > 0 s, got {args.ramp_out}")
    print(
        f"# {args.stops} stops per gait drawn from its certified span (seed {args.seed}), "
        f"{'each in a drawn world' if args.drawn else 'nominal model'}; sustained tracking "
        "error of each stop's ramp-out"
    )
    print(
        "| gait | ramp-out s | span s | ramp-outs' sustained tracking, rad | past the share "
        "| past the fault limit | elsewhere, rad |"
    )
    print("|---|---|---|---|---|---|---|")
    for path in args.gaits:
        gait = load_gait(path)
        robot = load_robot(gait.robot.name)
        span = gait.certified_span
        if span is None:
            raise SystemExit(f"{path}: not certified: nothing to stop within")
        if args.ramp_out is not None:
            span -= args.ramp_out - gait.ramp_out
            gait = gait.model_copy(update={"ramp_out": args.ramp_out})
        limit = robot.safety.tracking_error_limit
        cycles = robot.safety.tracking_error_cycles
        rng = np.random.default_rng(args.seed)
        started = time.perf_counter()
        outs, elsewhere = [], 0.0
        stops = rng.uniform(1.0 / robot.control.command_rate_hz, span, args.stops)
        for k, stop in enumerate(stops):
            steering = SteeringRun() if gait.steering is not None else None
            world = drawn_variant(rng, f"stop{k}") if args.drawn else None
            replay = replay_gait(
                gait, robot, duration=float(stop), variant=world, steering=steering
            )
            error = np.abs(replay.setpoint - replay.position)
            out = replay.phase == "RAMP_OUT"
            first = int(np.flatnonzero(out)[0])
            # The guard's run of cycles may begin before the ramp-out: count those that end in it.
            outs.append(sustained_tracking_error(error[max(0, first - cycles + 1) :], cycles))
            elsewhere = max(elsewhere, sustained_tracking_error(error[:first], cycles))
        worst = np.array(outs)
        share = TRACKING_SHARE * limit
        print(
            f"| {path.name} | {gait.ramp_out:g} | {span:.1f} | {worst.min():.3f}–{worst.max():.3f} "
            f"| {(worst > share).sum()} of {args.stops} (> {share:.2f}) "
            f"| {(worst > limit).sum()} (> {limit:.2f}) | {elsewhere:.3f} |",
            flush=True,
        )
        print(f"# {path.name}: {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
