#!/usr/bin/env python3
"""Does the bus run what the certificate says?  Lock-step bus runs against the studio's replay.

    .venv/bin/python benchmarks/bus_fidelity.py [GAIT.json:ROBOT:SECONDS ...]
        [--lines DEG ...] [--nudges N]

For each gait: ``studio.sim.busrun.lockstep_bus_run`` (the executor and firmware_sim's MuJoCo plant
on one python-can virtual bus, firmware_sim stepped to each cycle's deadline) and
``studio.sim.replay.replay_gait`` (the law certification uses) for the same seconds of gait;
prints distance along the line and lateral divergence of each, their ratio and the joints'
worst gap.  The default rows are the gaits of docs/results.md's command-law table.

``--lines``: a steered gait is run holding each of these lines (° from the gait's own, the
executor's ``heading_offset``), IMU exact, bus against the steered replay, distance along and
largest offset across that line.  ``--nudges N``: the replay again N times with every joint's
offset moved by a normal draw of 1e-5 rad, and the spread of its distance / the unnudged one's
and of its lateral: what the gait's own chaos does, to judge the bus's gap against.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from firmware_sim.imu import ImuErrors
from onboard.executor import ExecutorConfig
from shared.gaitfile import GaitFile, load_gait
from shared.robot import RobotDescription, load_robot
from studio.sim.busrun import lockstep_bus_run
from studio.sim.physics import SnakePhysics
from studio.sim.replay import (
    LINE_YAW_OFFSET,
    Replay,
    SteeringRun,
    line_coordinates,
    link_centre,
    replay_gait,
)

EXACT_IMU = ImuErrors(attitude_noise=0.0, rate_noise=0.0, bias_walk=0.0, latency=0.0)
NUDGE = 1e-5  # rad of offset per joint, --nudges

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [
    "gaits/seels-fourier-k4h.json:seels:4",
    "studio/zoo/gaits/seels-straight-k2h-cma.json:seels:17.2",
    "studio/zoo/gaits/eels-smooth-k4h-cma.json:eels:20",
    "gaits/eels-learned-fourier-k4h.json:eels:20",
]


def nudged(gait: GaitFile, rng: np.random.Generator) -> GaitFile:
    """``gait`` with every joint's offset moved by a normal draw of :data:`NUDGE` rad."""
    joints = tuple(
        joint.model_copy(update={"offset": joint.offset + float(rng.normal(0.0, NUDGE))})
        for joint in gait.form.joints
    )
    return gait.model_copy(update={"form": gait.form.model_copy(update={"joints": joints})})


def on_line(
    robot: RobotDescription, gait: GaitFile, duration: float, line: float | None
) -> tuple[float, float, Replay]:
    """The replay's (distance along, largest |offset| across) its line, and the replay: the
    plain one when ``line`` is None, else the steered one holding ``line`` rad."""
    if line is None:
        replay = replay_gait(gait, robot, duration=duration)
        metrics = replay.metrics()
        return metrics.distance, metrics.lateral_divergence, replay
    replay = replay_gait(gait, robot, duration=duration, steering=SteeringRun(heading_offset=line))
    along, across = line_coordinates(replay.chassis_origin, LINE_YAW_OFFSET + line)
    return float(along[-1]), float(np.abs(across).max()), replay


def row(
    robot: RobotDescription,
    gait: GaitFile,
    path: str,
    duration: float,
    degrees: float | None,
    nudges: int,
) -> str:
    line = None if degrees is None else math.radians(degrees)
    started = time.perf_counter()
    if line is None:
        bus = lockstep_bus_run(robot, gait, duration)
        bus_along, bus_lateral = bus.metrics["distance"], bus.metrics["lateral_divergence"]
    else:
        config = ExecutorConfig(heading_offset=line)
        bus = lockstep_bus_run(robot, gait, duration, config=config, imu_errors=EXACT_IMU)
        masses = SnakePhysics(robot).link_masses()
        along, across = line_coordinates(link_centre(bus.links, masses), LINE_YAW_OFFSET + line)
        bus_along, bus_lateral = float(along[-1]), float(np.abs(across).max())
    along, lateral, replay = on_line(robot, gait, duration, line)
    cycles = min(len(bus.position), len(replay.position) - 1)
    joints = float(np.abs(bus.position[:cycles] - replay.position[1 : cycles + 1]).max())
    spread = ""
    if nudges:
        rng = np.random.default_rng(0)
        runs = [on_line(robot, nudged(gait, rng), duration, line)[:2] for _ in range(nudges)]
        ratios = [a / along for a, _ in runs]
        laterals = [c for _, c in runs]
        spread = (
            f" | {min(ratios):.4f}–{max(ratios):.4f}, {min(laterals):.3f}–{max(laterals):.3f} m"
        )
    where = "" if degrees is None else f" {degrees:+g}°"
    return (
        f"| `{path}`{where} | {duration:g} | {along:.3f} m, {lateral:.3f} m "
        f"| {bus_along:.3f} m, {bus_lateral:.3f} m | {bus_along / along:.4f} | {joints:.3f} rad"
        f"{spread} | {time.perf_counter() - started:.1f} |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rows", nargs="*", default=DEFAULT, help="GAIT.json:ROBOT:SECONDS")
    parser.add_argument(
        "--lines", type=float, nargs="+", metavar="DEG", help="steer on these lines (module text)"
    )
    parser.add_argument("--nudges", type=int, default=0, help="nudged replays (module text)")
    args = parser.parse_args()
    if args.nudges < 0:
        parser.error("--nudges must not be negative")
    nudged_head = " | replay nudged by 1e-5 rad: distance / its, lateral" if args.nudges else ""
    print(
        "| gait | s | replay: distance, lateral | bus: distance, lateral | bus / replay "
        f"| joints, worst gap{nudged_head} | wall s |"
    )
    print("|---|---|---|---|---|---|" + ("---|" if args.nudges else "") + "---|")
    for spec in args.rows:
        path, name, seconds = spec.rsplit(":", 2)
        robot, gait = (
            load_robot(name),
            load_gait(ROOT / path if not Path(path).is_absolute() else path),
        )
        for degrees in args.lines or [None]:
            print(row(robot, gait, path, float(seconds), degrees, args.nudges), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
