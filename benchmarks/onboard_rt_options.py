#!/usr/bin/env python3
"""What each real-time option of ``snakegait-onboard run`` changes, measured.

    .venv/bin/python benchmarks/onboard_rt_options.py [--rate 200] [--seconds 20]

Each row is a fresh process that applies the options the way ``run`` does
(``onboard.cli.apply_realtime_options``: SCHED_FIFO, CPU affinity, ``mlockall``), sets the
executor's spin, and then holds the rate against firmware_sim's ideal plant on a virtual bus
(``benchmarks/onboard_speed.py``'s ``hold``).  The options act on the whole process, firmware_sim's
thread included, as they would on the robot's daemon; the table prints what the kernel reported.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import onboard_speed  # the benchmark beside this one (run as a script: its folder is on the path)

from onboard.cli import apply_realtime_options
from onboard.executor import ExecutorConfig

CASES: list[tuple[str, dict[str, object]]] = [
    ("none (spin 1 ms: the default)", {}),
    ("no spin (sleep to the deadline)", {"spin": 0.0}),
    ("--rt-priority 50", {"priority": 50}),
    ("--cpu 1", {"cpu": 1}),
    ("--mlock", {"lock": True}),
    ("--rt-priority 50 --cpu 1 --mlock", {"priority": 50, "cpu": 1, "lock": True}),
]


def child(case: dict[str, object], rate: float, seconds: float) -> None:
    priority, cpu = case.get("priority"), case.get("cpu")
    report = apply_realtime_options(
        int(priority) if isinstance(priority, int) else None,
        int(cpu) if isinstance(cpu, int) and cpu < (os.cpu_count() or 1) else None,
        bool(case.get("lock", False)),
    )
    spin = case.get("spin")
    spin_s = float(spin) if isinstance(spin, float) else ExecutorConfig().spin
    result = onboard_speed.hold(rate, seconds, spin=spin_s)
    print(json.dumps({"applied": "; ".join(report), **result}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--case", type=int, help=argparse.SUPPRESS)  # the child's row
    args = parser.parse_args()
    if args.case is not None:
        child(CASES[args.case][1], args.rate, args.seconds)
        return
    print(f"{args.rate:.0f} Hz against firmware_sim's ideal plant, {args.seconds:.0f} s a row")
    print(f"  {'options':<36} {'overruns':>8} {'p50 µs':>7} {'p99 µs':>8} {'max µs':>8}  applied")
    for index, (name, _) in enumerate(CASES):
        out = subprocess.run(
            [
                sys.executable,
                __file__,
                "--case",
                str(index),
                "--rate",
                str(args.rate),
                "--seconds",
                str(args.seconds),
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
        if out.returncode != 0 or not lines:
            print(f"  {name:<36} failed: {out.stderr.strip().splitlines()[-1:]}")
            continue
        r = json.loads(lines[-1])
        print(
            f"  {name:<36} {r['overruns']:>8.0f} {r['p50_us']:>7.1f} {r['p99_us']:>8.1f} "
            f"{r['max_us']:>8.0f}  {r['applied']}"
        )


if __name__ == "__main__":
    main()
