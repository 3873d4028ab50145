"""How long `snakegait-studio view` takes on a long onboard log, and how big the recording is.

    python benchmarks/view_speed.py [--minutes 10] [--rate-hz 100] [--robot eels]

Writes a synthetic onboard log (candump: every joint's MIT command and reply each cycle, a
travelling-wave gait; an events file), converts it with ``studio.view.recording`` and prints a
table. Targets (the rerun issue): a 10-minute log at 100 Hz in ≤ 30 s, into ≤ 50 MB.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from shared.mit import MitRanges, encode_commands, encode_replies
from shared.robot import load_robot
from studio.view.recording import load_run, write_recording


def write_log(folder: Path, robot_name: str, minutes: float, rate_hz: float) -> int:
    robot = load_robot(robot_name)
    ranges = MitRanges.for_robot(robot)
    n = robot.n_joints
    cycles = round(minutes * 60 * rate_hz)
    t = np.arange(cycles) / rate_hz
    p = 0.5 * np.sin(2 * np.pi * 0.5 * t[:, None] + 0.6 * np.arange(n))
    ids = np.array(robot.can_ids())
    folder.mkdir(parents=True, exist_ok=True)
    t0 = 1_800_000_000.0
    with (folder / "can.log").open("w", encoding="ascii") as out:
        for k in range(cycles):
            commands = encode_commands(
                p[k], np.zeros(n), np.full(n, 1000.0), np.full(n, 50.0), 0.0, ranges
            )
            replies = encode_replies(ids, p[k] - 0.02, np.zeros(n), np.full(n, 1.5), ranges)
            stamp = t0 + t[k]
            out.writelines(
                f"({stamp:.6f}) can0 {i:03X}#{bytes(f).hex().upper()} T\n"
                for i, f in zip(ids, np.asarray(commands), strict=True)
            )
            out.writelines(
                f"({stamp + 0.0005:.6f}) can0 000#{bytes(f).hex().upper()} R\n"
                for f in np.asarray(replies)
            )
    events = [{"time": t0, "kind": "lifecycle", "text": "ARMED: -> RAMP_IN"}]
    events += [
        {"time": t0 + s, "kind": "loop", "cycles": int(rate_hz)} for s in range(int(minutes * 60))
    ]
    (folder / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    return cycles


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=100.0)
    parser.add_argument("--robot", default="eels")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "logs"
        started = time.perf_counter()
        cycles = write_log(folder, args.robot, args.minutes, args.rate_hz)
        made = time.perf_counter() - started
        size_log = (folder / "can.log").stat().st_size
        started = time.perf_counter()
        run = load_run(folder, args.robot)
        parsed = time.perf_counter() - started
        out = Path(tmp) / "log.rrd"
        started = time.perf_counter()
        write_recording(run, out)
        logged = time.perf_counter() - started
        rows = [
            ("log", f"{args.minutes:g} min at {args.rate_hz:g} Hz, {args.robot}: {cycles} cycles"),
            ("can.log", f"{size_log / 1e6:.1f} MB (written in {made:.1f} s)"),
            ("parse + decode", f"{parsed:.1f} s"),
            ("write .rrd", f"{logged:.1f} s"),
            ("total view", f"{parsed + logged:.1f} s (target ≤ 30 s)"),
            (".rrd size", f"{out.stat().st_size / 1e6:.1f} MB (target ≤ 50 MB)"),
        ]
    for name, value in rows:
        print(f"{name:<16} {value}")


if __name__ == "__main__":
    main()
