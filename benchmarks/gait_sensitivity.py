#!/usr/bin/env python3
"""How much a gait's heading depends on small changes: of its coefficients, and of the ground.

    .venv/bin/python benchmarks/gait_sensitivity.py GAIT.json --robot eels [--draws 8]
        [--sigma 0.5] [--frictions 0.8 0.9 1.1 1.2] [--ramps -0.5 0.5] [--duration 30]

Replays the gait as it is, then ``--draws`` copies with every joint's offset, amplitude scale
and (``--phases``) time shift moved by a normal draw of ``--sigma`` search units
(``studio.gaits.search``: 0.05 rad of offset, 10 % of amplitude, 0.05 rad of phase per unit),
each projected into the certified limits, then the gait itself on each ground friction µ and
with its ramp-in lengthened by each of ``--ramps`` s.  Prints distance along the line, lateral
divergence, the heading of travel over the first period after the ramp-in and its mean change
per period (degrees, from the chassis path over windows of ``--period`` s): an open-loop gait
whose heading is set by its start and whose turning rate moves with the ground cannot be made to
keep a line by tuning it.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from shared.gaiteval import coefficients
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.limits import scale_into_limits
from studio.gaits.search import PHASE_STEP, SearchSettings, candidate, gait_with
from studio.sim.physics import ModelVariant
from studio.sim.replay import Replay, line_coordinates, replay_gait


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--draws", type=int, default=8)
    parser.add_argument("--sigma", type=float, default=0.5, help="search units (default 0.5)")
    parser.add_argument("--phases", action="store_true", help="also shift each joint in time")
    parser.add_argument("--frictions", type=float, nargs="*", default=[0.8, 0.9, 1.1, 1.2])
    parser.add_argument("--ramps", type=float, nargs="*", default=[-0.5, 0.5], help="s")
    parser.add_argument("--period", type=float, default=2.0, help="s per heading window")
    parser.add_argument("--duration", type=float, default=30.0, help="s of gait per replay")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = load_robot(args.robot)
    gait = load_gait(args.gait)
    settings = SearchSettings(phase_step=PHASE_STEP if args.phases else 0.0)
    base = coefficients(gait)
    rng = np.random.default_rng(args.seed)

    def row(label: str, variant: ModelVariant | None = None, g=gait) -> None:  # type: ignore[no-untyped-def]
        started = time.perf_counter()
        replay = replay_gait(g, robot, duration=args.duration, variant=variant)
        metrics = replay.metrics()
        heading = travel_headings(replay, g.ramp_in, g.ramp_in + args.duration, args.period)
        print(
            f"| {label} | {metrics.distance:.2f} | {metrics.lateral_divergence:.2f} "
            f"| {heading[0]:+.2f} | {np.mean(np.diff(heading)):+.3f} "
            f"| {metrics.max_tracking_error:.3f} | {time.perf_counter() - started:.1f} |",
            flush=True,
        )

    print(f"# {args.gait.name} on {robot.name}, {args.duration:g} s of gait per replay")
    print(
        f"| replay | distance m | lateral m | heading after the ramp-in ° "
        f"| turn ° per {args.period:g} s | max tracking rad | wall s |"
    )
    print("|---|---|---|---|---|---|---|")
    row("as it is")
    size = settings.dimensions(base.n_joints)
    for k in range(args.draws):
        x = args.sigma * rng.standard_normal(size)
        moved, _ = scale_into_limits(candidate(base, x, settings), robot)
        changed = gait_with(gait, moved, robot, f"{gait.gait_id}-d{k}", "sensitivity draw")
        row(f"draw {k} (σ {args.sigma:g})", g=changed)
    for mu in args.frictions:
        row(f"µ {mu:g}", ModelVariant(f"µ {mu}", friction=mu))
    for shift in args.ramps:
        ramp = max(gait.ramp_in + shift, 0.0)
        row(f"ramp-in {ramp:.2f} s", g=gait.model_copy(update={"ramp_in": ramp}))
    return 0


def travel_headings(replay: Replay, start: float, end: float, period: float) -> np.ndarray:
    """Heading of the chassis's travel (degrees from the line) over each ``period`` s window
    from ``start`` to ``end`` s of the replay."""
    along, across = line_coordinates(replay.chassis_origin)
    headings = []
    for t0 in np.arange(start, end - period + 1e-9, period):
        i, j = np.searchsorted(replay.time, [t0, t0 + period])
        j = min(j, replay.time.size - 1)
        headings.append(math.degrees(math.atan2(across[j] - across[i], along[j] - along[i])))
    return np.array(headings)


if __name__ == "__main__":
    raise SystemExit(main())
