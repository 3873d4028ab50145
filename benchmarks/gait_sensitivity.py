#!/usr/bin/env python3
"""How much a gait's heading depends on small changes: of its coefficients, and of the ground.

    .venv/bin/python benchmarks/gait_sensitivity.py GAIT.json --robot eels [--draws 8]
        [--sigma 0.5] [--frictions 0.8 0.9 1.1 1.2] [--duration 30]

Replays the gait as it is, then ``--draws`` copies with every joint's offset, amplitude scale
and (``--phases``) time shift moved by a normal draw of ``--sigma`` search units
(``studio.gaits.search``: 0.05 rad of offset, 10 % of amplitude, 0.05 rad of phase per unit),
each projected into the certified limits, then the gait itself on each ground friction µ.
Prints distance along the line and lateral divergence per replay: an open-loop gait whose
lateral divergence jumps under changes this small cannot be made to keep a line by tuning it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from shared.gaiteval import coefficients
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.distill import scale_into_limits
from studio.gaits.search import PHASE_STEP, SearchSettings, candidate, gait_with
from studio.sim.physics import ModelVariant
from studio.sim.replay import replay_gait


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gait", type=Path)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--draws", type=int, default=8)
    parser.add_argument("--sigma", type=float, default=0.5, help="search units (default 0.5)")
    parser.add_argument("--phases", action="store_true", help="also shift each joint in time")
    parser.add_argument("--frictions", type=float, nargs="*", default=[0.8, 0.9, 1.1, 1.2])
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
        metrics = replay_gait(g, robot, duration=args.duration, variant=variant).metrics()
        print(
            f"| {label} | {metrics.distance:.2f} | {metrics.lateral_divergence:.2f} "
            f"| {metrics.max_tracking_error:.3f} | {time.perf_counter() - started:.1f} |",
            flush=True,
        )

    print(f"# {args.gait.name} on {robot.name}, {args.duration:g} s of gait per replay")
    print("| replay | distance m | lateral m | max tracking rad | wall s |")
    print("|---|---|---|---|---|")
    row("as it is")
    size = settings.dimensions(base.n_joints)
    for k in range(args.draws):
        x = args.sigma * rng.standard_normal(size)
        moved, _ = scale_into_limits(candidate(base, x, settings), robot)
        changed = gait_with(gait, moved, robot, f"{gait.gait_id}-d{k}", "sensitivity draw")
        row(f"draw {k} (σ {args.sigma:g})", g=changed)
    for mu in args.frictions:
        row(f"µ {mu:g}", ModelVariant(f"µ {mu}", friction=mu))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
