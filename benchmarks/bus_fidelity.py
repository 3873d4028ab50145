#!/usr/bin/env python3
"""Does the bus run what the certificate says?  Lock-step bus runs against the studio's replay.

    .venv/bin/python benchmarks/bus_fidelity.py [GAIT.json:ROBOT:SECONDS ...]

For each gait: ``studio.sim.busrun.lockstep_bus_run`` (the executor and firmware_sim's MuJoCo plant
on one python-can virtual bus, firmware_sim stepped to each cycle's deadline) and
``studio.sim.replay.replay_gait`` (the law certification uses) for the same seconds of gait;
prints distance along the line and lateral divergence of each, and their ratio.  The default
rows are the gaits of docs/results.md's command-law table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.sim.busrun import lockstep_bus_run
from studio.sim.replay import replay_gait

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [
    "gaits/seels-fourier-k4h.json:seels:4",
    "studio/zoo/gaits/seels-straight-k2h-cma.json:seels:17.2",
    "studio/zoo/gaits/eels-smooth-k4h-cma.json:eels:20",
    "gaits/eels-learned-fourier-k4h.json:eels:20",
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rows", nargs="*", default=DEFAULT, help="GAIT.json:ROBOT:SECONDS")
    args = parser.parse_args()
    print(
        "| gait | s | replay: distance, lateral | bus: distance, lateral | bus / replay | wall s |"
    )
    print("|---|---|---|---|---|---|")
    for row in args.rows:
        path, name, seconds = row.rsplit(":", 2)
        robot, gait = (
            load_robot(name),
            load_gait(ROOT / path if not Path(path).is_absolute() else path),
        )
        duration = float(seconds)
        started = time.perf_counter()
        bus = lockstep_bus_run(robot, gait, duration).metrics
        replay = replay_gait(gait, robot, duration=duration).metrics()
        print(
            f"| `{path}` | {duration:g} "
            f"| {replay.distance:.2f} m, {replay.lateral_divergence:.2f} m "
            f"| {bus['distance']:.2f} m, {bus['lateral_divergence']:.2f} m "
            f"| {bus['distance'] / replay.distance:.3f} | {time.perf_counter() - started:.1f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
