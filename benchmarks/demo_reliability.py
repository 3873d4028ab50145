"""Run the demo N times and count the runs that pass (exit 0, no fault, bus / replay ≥ 0.95,
and, when the demo steered, the bus run within 0.5 m of its line by firmware_sim's ground truth).

    .venv/bin/python benchmarks/demo_reliability.py --runs 20
    .venv/bin/python benchmarks/demo_reliability.py --runs 20 --load

``--load`` keeps a busy loop pinned to the last core for the whole benchmark (the demo's own
processes are left free to run anywhere), as a second job would on a 2-core machine.  Each run
is a fresh ``snakegait-studio demo`` in a process of its own, in its own output folder (under
``--keep DIR`` if given, else a temporary folder removed at the end).  Prints one row per run —
bus, exit code, faults, overruns, worst lateness, bus / replay distance, lateral divergence —
then the pass count.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from onboard.logs import read_events

GOAL_RATIO = 0.95
GOAL_LATERAL = 0.5  # m off the line, for a steered demo


def _busy_loop(core: int) -> subprocess.Popen[bytes]:
    code = f"import os\nos.sched_setaffinity(0, {{{core}}})\nwhile True:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


def _one_run(out: Path, robot: str, duration: float | None, log: Path) -> dict[str, Any]:
    command = [sys.executable, "-m", "studio", "demo", "--robot", robot, "--out", str(out)]
    if duration is not None:
        command += ["--duration", str(duration)]
    started = time.monotonic()
    with log.open("w") as sink:
        code = subprocess.run(command, stdout=sink, stderr=subprocess.STDOUT, check=False)
    row: dict[str, Any] = {"exit": code.returncode, "wall_s": time.monotonic() - started}
    summary_path = out / "summary.json"
    if not summary_path.exists():
        lines = log.read_text().strip().splitlines()
        row.update(bus="-", faults=[lines[-1] if lines else "no output"], overruns=None)
        row.update(ratio=float("nan"), worst_ms=float("nan"), lateral=float("nan"))
        row.update(steered=False)
        return row
    summary = json.loads(summary_path.read_text())
    events = read_events(out / "onboard")
    worst = max((e.get("worst_late_ms", 0.0) for e in events), default=0.0)
    row.update(
        bus=summary["bus"].split(" ")[0],
        faults=summary["faults"],
        overruns=summary["overruns"],
        ratio=summary["distance_ratio"],
        worst_ms=worst,
        lateral=summary["bus_run"]["lateral_divergence"],
        steered=bool(summary.get("steered")),
    )
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="demo runs (default 20)")
    parser.add_argument("--load", action="store_true", help="busy loop pinned to the last core")
    parser.add_argument("--robot", default="eels")
    parser.add_argument("--duration", type=float, help="s of gait on the bus (demo default)")
    parser.add_argument("--keep", type=Path, help="keep every run's folder under DIR")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be ≥ 1")
    root = args.keep or Path(tempfile.mkdtemp(prefix="demo-reliability-"))
    root.mkdir(parents=True, exist_ok=True)
    cores = sorted(os.sched_getaffinity(0))
    load = _busy_loop(cores[-1]) if args.load else None
    print(
        f"demo reliability: {args.runs} runs of {args.robot}, "
        f"{'loaded: a busy loop on CPU ' + str(cores[-1]) if load else 'quiet'}, "
        f"{len(cores)} CPUs",
        flush=True,
    )
    header = f"{'run':>3}  {'bus':<9} {'exit':>4}  {'overruns':>8}  {'worst late ms':>13}"
    header += f"  {'bus/replay':>10}  {'lateral m':>9}  {'wall s':>6}  faults"
    print(header, flush=True)
    passed = 0
    try:
        for run in range(1, args.runs + 1):
            out = root / f"run-{run:02d}"
            row = _one_run(out, args.robot, args.duration, root / f"run-{run:02d}.log")
            ok = row["exit"] == 0 and not row["faults"] and row["ratio"] >= GOAL_RATIO
            ok = ok and (not row["steered"] or row["lateral"] <= GOAL_LATERAL)
            passed += ok
            overruns = "-" if row["overruns"] is None else str(row["overruns"])
            print(
                f"{run:>3}  {row['bus']:<9} {row['exit']:>4}  {overruns:>8}  "
                f"{row['worst_ms']:>13.2f}  {row['ratio']:>10.3f}  {row['lateral']:>9.2f}  "
                f"{row['wall_s']:>6.0f}  "
                f"{'; '.join(row['faults']) or 'none'}{'' if ok else '  FAIL'}",
                flush=True,
            )
    finally:
        if load is not None:
            load.kill()
            load.wait()
    print(
        f"passed {passed} of {args.runs} (exit 0, no fault, bus / replay ≥ {GOAL_RATIO}, "
        f"steered: lateral ≤ {GOAL_LATERAL} m)"
    )
    if args.keep is None:
        import shutil  # noqa: PLC0415

        shutil.rmtree(root, ignore_errors=True)
    return 0 if passed == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
