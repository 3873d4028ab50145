#!/usr/bin/env python3
"""Onboard executor speed: per-cycle compute, the highest rate held, period error, bus load.

    .venv/bin/python benchmarks/onboard_speed.py [--hold-seconds 60] [--rt-priority N] [--cpu K]
        [--mlock]

(``benchmarks/onboard_rt_options.py`` compares those options row by row.)

* per-cycle compute: the executor's ``compute`` (evaluate φ, φ̇ with the shared GaitClock, the
  set-point guards, the MIT encoder), 20 joints, K = 1, 8, 75, median of 19,000 cycles;
* highest rate held: the executor against firmware_sim's ideal plant on a python-can virtual
  bus (both in this process), for ``--hold-seconds`` at each rate, zero missed deadlines;
* period error p50 / p99 / max (cycle start to cycle start, minus the period, as the executor
  records it), and how far firmware_sim's own real-time loop fell behind;
* the machine's floor: a bare sleep-and-spin deadline loop, nothing else in the process;
* what one interpreter does per 1 kHz cycle when the executor and firmware_sim share it;
* the load a classic 1 Mbit/s CAN bus would carry at a rate: 20 commands + 20 replies a cycle.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import threading
import time
import timeit
import uuid
from typing import Any

import can
import numpy as np

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants import IdealPlant
from onboard.cli import apply_realtime_options
from onboard.executor import Executor, ExecutorConfig, FaultError, State, sleep_then_spin
from shared.gaitfile import parse_gait
from shared.robot import RobotDescription, description_hash, load_robot

ROBOT = load_robot("eels")


def at_rate(rate_hz: float) -> RobotDescription:
    """EELS with its command rate set to ``rate_hz``: the executor runs only at its robot's
    certified rate, so a capacity test at other rates runs a description of its own."""
    control = ROBOT.control.model_copy(update={"command_rate_hz": rate_hz})
    return ROBOT.model_copy(update={"control": control})


def gait_dict(k: int, ramp: float = 0.2) -> dict[str, Any]:
    joints = [
        {
            "joint": j.name,
            "offset": 0.0,
            "components": [
                {
                    "amplitude": 0.3 / k,
                    "frequency_hz": 0.5 * (c + 1) / k,
                    "phase": (0.3 * n + c) % (2 * math.pi),
                }
                for c in range(k)
            ],
        }
        for n, j in enumerate(ROBOT.joints)
    ]
    return {
        "schema_version": 1,
        "gait_id": f"bench-k{k}",
        "robot": {"name": "eels", "description_hash": description_hash(ROBOT)},
        "form": {"kind": "fourier", "joints": joints},
        "duration": "periodic",
        "ramp_in": ramp,
        "ramp_out": ramp,
        "provenance": {"created_at": "2026-12-13T00:00:00Z", "code_version": "bench"},
    }


def cycle_compute(k: int) -> float:
    """Median µs of the executor's own ``compute`` (RUNNING: gait clock, guards, encoder) over
    consecutive scheduled instants, as the loop calls it."""
    gait = parse_gait(json.dumps(gait_dict(k)))
    bus = can.Bus(interface="virtual", channel=f"compute-{uuid.uuid4()}")
    try:
        executor = Executor(ROBOT, gait, bus)
        cycle = iter(range(10**9))
        dt = executor.dt

        def one() -> None:
            t = next(cycle) * dt
            executor.compute(t, t, State.RUNNING)

        runs = timeit.repeat(one, number=1, repeat=20000)
    finally:
        bus.shutdown()
    return float(np.median(runs[1000:])) * 1e6


def hold(rate_hz: float, seconds: float, spin: float | None = None) -> dict[str, float]:
    channel = f"hold-{uuid.uuid4()}"
    host = can.Bus(interface="virtual", channel=channel)
    firmware = can.Bus(interface="virtual", channel=channel)
    robot = at_rate(rate_hz)
    sim = FirmwareSim(robot, firmware, IdealPlant(robot))
    stop = threading.Event()
    thread = threading.Thread(target=sim.run_realtime, args=(stop,))
    thread.start()
    try:
        gait = parse_gait(json.dumps(gait_dict(8)))
        cycles = math.ceil((seconds + 0.5) * rate_hz) + 10
        executor = Executor(
            robot,
            gait,
            host,
            ExecutorConfig(
                overrun_streak=10**9,
                start_history=cycles,
                spin=ExecutorConfig().spin if spin is None else spin,
            ),
        )
        executor.arm()
        try:
            executor.run(duration=seconds)
        except FaultError as exc:
            print(f"  {rate_hz:.0f} Hz: not held: {exc}"[:100])
        ok = executor.state == State.IDLE
    finally:
        stop.set()
        thread.join()
        host.shutdown()
        firmware.shutdown()
    errors = np.abs(executor.period_errors())
    return {
        "overruns": executor.stats.overruns,
        "ok": float(ok),
        "p50_us": float(np.percentile(errors, 50) * 1e6),
        "p99_us": float(np.percentile(errors, 99) * 1e6),
        "max_us": float(errors.max() * 1e6),
        "fw_behind_ms": sim.behind_s * 1e3,
    }


def bare_loop(rate_hz: float, seconds: float) -> dict[str, float]:
    """The machine's own floor: a deadline loop that only waits as the executor does (its own
    ``sleep_then_spin``, its default spin), with nothing else in the process.  Its errors are
    the OS's and the VM's."""
    dt = 1.0 / rate_hz
    spin = ExecutorConfig().period_spin(rate_hz)
    n = int(seconds * rate_hz)
    starts = np.zeros(n)
    origin = time.monotonic()
    for k in range(n):
        sleep_then_spin(origin + (k + 1) * dt, spin, time.monotonic)
        starts[k] = time.monotonic()
    errors = np.abs(np.diff(starts) - dt)
    return {
        "p50_us": float(np.percentile(errors, 50) * 1e6),
        "p99_us": float(np.percentile(errors, 99) * 1e6),
        "max_us": float(errors.max() * 1e6),
        "late": float(np.count_nonzero(errors > dt)),
    }


def interpreter_budget(rate_hz: float, cycles: int = 2000) -> dict[str, float]:
    """Median µs per control cycle of each party sharing the interpreter, run one after the
    other in lock-step: the executor's whole cycle (drain, checks, compute, send) and
    firmware_sim handling the cycle's frames and its physics steps."""
    channel = f"budget-{uuid.uuid4()}"
    host = can.Bus(interface="virtual", channel=channel)
    firmware = can.Bus(interface="virtual", channel=channel)
    try:
        robot = at_rate(rate_hz)
        sim = FirmwareSim(robot, firmware, IdealPlant(robot))
        gait = parse_gait(json.dumps(gait_dict(8)))
        executor = Executor(robot, gait, host, clock=lambda: sim.time)
        executor.wait = sim.advance_to
        executor.arm()
        steps = max(1, round(executor.dt / sim.physics_dt))
        own, frames, physics = [], [], []
        for k in range(cycles):
            t0 = time.perf_counter()
            executor._cycle(0.0, k * executor.dt, State.RUNNING)
            t1 = time.perf_counter()
            sim.poll()
            t2 = time.perf_counter()
            for _ in range(steps):
                sim.step()
            t3 = time.perf_counter()
            own.append(t1 - t0)
            frames.append(t2 - t1)
            physics.append(t3 - t2)
    finally:
        host.shutdown()
        firmware.shutdown()
    return {
        "executor_us": float(np.median(own) * 1e6),
        "firmware_frames_us": float(np.median(frames) * 1e6),
        "firmware_physics_us": float(np.median(physics) * 1e6),
    }


def bus_load(rate_hz: float) -> float:
    # Classic CAN, 11-bit ID, worst-case stuffing: 8 data bytes ≈ 135 bits, 6 bytes ≈ 115 bits.
    bits = 20 * 135 + 20 * 115
    return bits * rate_hz / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hold-seconds", type=float, default=60.0)
    parser.add_argument("--rates", default="100,200,300,500,1000")
    parser.add_argument("--rt-priority", type=int, metavar="N", help="SCHED_FIFO, as `run` does")
    parser.add_argument("--cpu", type=int, metavar="K", help="pin to CPU K, as `run` does")
    parser.add_argument("--mlock", action="store_true", help="mlockall, as `run` does")
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, python "
        f"{platform.python_version()}; 20 joints"
    )
    for line in apply_realtime_options(args.rt_priority, args.cpu, args.mlock):
        print(f"real-time: {line}")
    print("per-cycle compute (evaluate + guards + encode):")
    for k in (1, 8, 75):
        print(f"  K = {k:<3} {cycle_compute(k):8.1f} µs (median)")
    spin = ExecutorConfig().spin
    print(
        f"executor + firmware_sim ideal plant on a virtual bus, {args.hold_seconds:.0f} s each, "
        f"spin {spin * 1e6:.0f} µs (at most a fifth of the period):"
    )
    print(
        f"  {'rate Hz':>8} {'held':>5} {'overruns':>9} {'|period error| p50 µs':>22} "
        f"{'p99 µs':>8} {'max µs':>9} {'fw lag ms':>9} {'1 Mbit/s CAN load':>18}"
    )
    for rate in (float(r) for r in args.rates.split(",")):
        result = hold(rate, args.hold_seconds)
        held = "yes" if result["ok"] and result["overruns"] == 0 else "no"
        print(
            f"  {rate:>8.0f} {held:>5} {result['overruns']:>9.0f} {result['p50_us']:>22.1f} "
            f"{result['p99_us']:>8.1f} {result['max_us']:>9.0f} {result['fw_behind_ms']:>9.1f} "
            f"{bus_load(rate):>17.0%}"
        )
    print("the machine's floor, a bare deadline loop (sleep + spin, nothing else running):")
    for rate in (100.0, 200.0, 1000.0):
        floor = bare_loop(rate, min(args.hold_seconds, 20.0))
        print(
            f"  {rate:>8.0f} Hz: |period error| p50 {floor['p50_us']:.1f} µs, "
            f"p99 {floor['p99_us']:.1f} µs, max {floor['max_us']:.0f} µs, "
            f"{floor['late']:.0f} periods over a whole period late"
        )
    print("one interpreter's work per cycle at 1 kHz (lock-step, medians):")
    budget = interpreter_budget(1000.0)
    total = sum(budget.values())
    print(
        f"  executor cycle {budget['executor_us']:.0f} µs + firmware_sim frames "
        f"{budget['firmware_frames_us']:.0f} µs + physics {budget['firmware_physics_us']:.0f} µs "
        f"= {total:.0f} µs of the 1000 µs period"
    )
    print(
        f"  classic CAN saturates at ≈ {1e6 / (20 * 135 + 20 * 115):.0f} Hz "
        f"(worst-case stuffing) to {1e6 / (20 * 111 + 20 * 95):.0f} Hz (none) for 20 joints"
    )
    assert math.isfinite(bus_load(100.0))


if __name__ == "__main__":
    main()
