#!/usr/bin/env python3
"""The executor's compute per cycle with steering against without, side by side.

    .venv/bin/python benchmarks/steering_cost.py [--cycles 5000] [--paced-cycles 1000] [--repeats 5]

Both run the same searched EELS formula (``studio/zoo/gaits/eels-smooth-k4h-cma-steer.json``,
20 joints) through ``Executor.compute`` in RUNNING: without steering (``steer=False``, the
formula open-loop) and with it (an IMU sample's two frames fed to the receiver, as the bus
drain does, then the receiver's take, the controller — forward kinematics of the measured
joints and the virtual chassis heading every ``update_every`` cycles —, the input shaper, the
taper).  The two executors run cycle by cycle in turn, so the machine's drift falls on both.
Two rhythms: **paced**, each cycle on its own slot with the process asleep between them, as
the executor runs (a cycle then starts with cold caches and costs several times more), and
**back to back** (warm caches).  Medians of the repeats' means and ratios.  The issue's bar:
with steering ≤ 1.5× without.
"""

from __future__ import annotations

import argparse
import gc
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


def interleaved(
    executors: dict[bool, Executor], cycles: int, pace: float | None = None
) -> dict[bool, float]:
    """Mean µs per cycle of each executor, run cycle by cycle in turn (so the machine's drift
    falls on both alike), the collector off as in the executor's own loop: ``compute`` in
    RUNNING, and for a steering one first its IMU sample's two frames fed to the receiver
    (the bus drain's share).  ``pace`` s: each cycle starts on its own slot of that period, the
    process asleep in between, as the executor runs (its caches as cold as that leaves them);
    None: back to back (warm caches)."""
    frames = imu_frames()
    totals = dict.fromkeys(executors, 0.0)
    gc.collect()
    gc.disable()
    slot = time.perf_counter()
    try:
        for k in range(cycles):
            for key, executor in executors.items():
                if pace is not None:
                    slot += pace
                    time.sleep(max(0.0, slot - time.perf_counter()))
                receiver, imu = executor.imu_receiver, executor.robot.imu
                started = time.perf_counter()
                if receiver is not None and imu is not None:
                    orientation, rate = frames[k % 256]
                    receiver.feed(imu.can_id, orientation)
                    receiver.feed(imu.can_id + 1, rate)
                executor.compute(0.0, 5.0 + k * executor.dt, State.RUNNING)
                totals[key] += time.perf_counter() - started
    finally:
        gc.enable()
    return {key: total / cycles * 1e6 for key, total in totals.items()}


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


def measure(cycles: int, repeats: int, pace: float | None) -> tuple[list[float], ...]:
    """Per repeat: µs per cycle without steering, with it, and their ratio."""
    plain, steered, ratios = [], [], []
    for _ in range(repeats):
        (plain_executor, plain_bus), (steered_executor, steered_bus) = (
            _executor(False),
            _executor(True),
        )
        means = interleaved({False: plain_executor, True: steered_executor}, cycles, pace)
        plain.append(means[False])
        steered.append(means[True])
        ratios.append(means[True] / means[False])
        plain_bus.shutdown()
        steered_bus.shutdown()
    return plain, steered, ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=5000, help="back-to-back cycles a repeat")
    parser.add_argument(
        "--paced-cycles", type=int, default=1000, help="cycles a repeat at the command rate"
    )
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    probe, probe_bus = _executor(False)
    dt = probe.dt
    probe_bus.shutdown()
    print(
        f"# executor compute per cycle, EELS (20 joints), {args.repeats} repeats, the two "
        "executors cycle by cycle in turn"
    )
    print("| rhythm | without steering µs | with steering µs (IMU frames fed) | with / without |")
    print("|---|---|---|---|")
    verdicts = []
    for name, cycles, pace in (
        (f"paced, a cycle every {dt * 1e3:g} ms (the executor's)", args.paced_cycles, dt / 2),
        ("back to back (warm caches)", args.cycles, None),
    ):
        plain, steered, ratios = measure(cycles, args.repeats, pace)
        ratio = statistics.median(ratios)
        verdicts.append(f"{name.split(',')[0].split(' (')[0]} {ratio:.2f}×")
        print(
            f"| {name}, {cycles} cycles | {statistics.median(plain):.1f} "
            f"({min(plain):.1f}–{max(plain):.1f}) | {statistics.median(steered):.1f} "
            f"({min(steered):.1f}–{max(steered):.1f}) | {ratio:.2f}× "
            f"({min(ratios):.2f}–{max(ratios):.2f}) |",
            flush=True,
        )
    print(f"IMU frames fed, per sample, back to back: {feed_cost(args.cycles):.1f} µs")
    print(f"with / without (medians of the repeats' ratios; bar ≤ 1.5×): {', '.join(verdicts)}")


if __name__ == "__main__":
    main()
