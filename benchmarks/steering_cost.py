#!/usr/bin/env python3
"""The executor's compute per cycle with steering against without, side by side.

    .venv/bin/python benchmarks/steering_cost.py [--cycles 5000] [--repeats 5]

Both run the same searched EELS formula (``studio/zoo/gaits/eels-smooth-k4h-cma-steer.json``,
20 joints) through ``Executor.compute`` in RUNNING: without steering (``steer=False``, the
formula open-loop) and with it (an accepted IMU sample every cycle: the receiver's take, forward
kinematics of the measured joints, the virtual chassis heading, the controller, the input
shaper, the taper).  Feeding the IMU's two frames to the receiver (the bus drain's share) is
timed apart.  Alternating repeats in one process; medians of µs per cycle and their ratio.
The issue's bar: with steering ≤ 1.5× without.
"""

from __future__ import annotations

import argparse
import statistics
import time
import uuid
from pathlib import Path

import can
import numpy as np

from onboard.executor import Executor, ExecutorConfig, State
from shared.gaitfile import load_gait
from shared.imu import encode_orientation, encode_rate
from shared.robot import load_robot

GAIT = Path(__file__).resolve().parent.parent / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"


def _executor(steer: bool) -> tuple[Executor, can.BusABC]:
    robot, gait = load_robot("eels"), load_gait(GAIT)
    bus = can.Bus(interface="virtual", channel=f"cost-{uuid.uuid4()}")
    executor = Executor(robot, gait, bus, config=ExecutorConfig(steer=steer))
    if executor.steerer is not None:
        executor.steerer.hold_line(0.0)
    return executor, bus


def imu_frames() -> list[tuple[bytes, bytes]]:
    """One sample's (orientation, rate) frames for each counter value, at rest."""
    return [
        (encode_orientation(np.array([1.0, 0.0, 0.0, 0.0]), seq), encode_rate(np.zeros(3), seq))
        for seq in range(256)
    ]


def per_cycle(executor: Executor, cycles: int) -> float:
    """µs per ``compute`` call in RUNNING, an IMU sample accepted before each when steering."""
    receiver = executor.imu_receiver
    frames = imu_frames()
    robot = executor.robot
    imu_id = robot.imu.can_id if robot.imu is not None else 0
    total = 0.0
    for k in range(cycles):
        if receiver is not None:
            orientation, rate = frames[k % 256]
            receiver.feed(imu_id, orientation)
            receiver.feed(imu_id + 1, rate)
        started = time.perf_counter()
        executor.compute(0.0, 5.0 + k * executor.dt, State.RUNNING)
        total += time.perf_counter() - started
    return total / cycles * 1e6


def feed_cost(cycles: int) -> float:
    """µs to feed one sample's two frames to the receiver (decode, pair, check)."""
    executor, bus = _executor(True)
    receiver = executor.imu_receiver
    robot = executor.robot
    if receiver is None or robot.imu is None:
        raise SystemExit("no IMU receiver: the description names no IMU")
    frames = imu_frames()
    started = time.perf_counter()
    for k in range(cycles):
        receiver.feed(robot.imu.can_id, frames[k % 256][0])
        receiver.feed(robot.imu.can_id + 1, frames[k % 256][1])
        receiver.take()
    bus.shutdown()
    return (time.perf_counter() - started) / cycles * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    runs: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(args.repeats):
        for steer in (False, True):
            executor, bus = _executor(steer)
            runs[steer].append(per_cycle(executor, args.cycles))
            bus.shutdown()
    plain, steered = statistics.median(runs[False]), statistics.median(runs[True])
    feed = feed_cost(args.cycles)
    print(f"# executor compute per cycle, EELS (20 joints), {args.cycles} cycles × {args.repeats}")
    print("| | µs per cycle (median of repeats) | repeats |")
    print("|---|---|---|")
    print(f"| without steering | {plain:.1f} | {', '.join(f'{x:.1f}' for x in runs[False])} |")
    print(f"| with steering | {steered:.1f} | {', '.join(f'{x:.1f}' for x in runs[True])} |")
    print(f"| IMU frames fed (per sample, in the drain) | {feed:.1f} | |")
    ratio = (steered + feed) / plain
    print(
        f"with / without: {steered / plain:.2f}× compute, {ratio:.2f}× with the IMU's frames "
        f"(bar ≤ 1.5×): {'met' if ratio <= 1.5 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
