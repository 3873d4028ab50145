"""Soak: the onboard daemon at 100 Hz against firmware_sim in its own process, for a long time.

    .venv/bin/python benchmarks/soak.py --minutes 60 [--cpu K] [--rt-priority N] [--log-dir DIR]

firmware_sim (ideal plant, niceness −10 where allowed) and ``snakegait-onboard run`` of a
periodic certified gait (a sine per joint) meet on a ``unixcan`` channel.  The daemon runs as
``onboard/systemd/`` deploys it: ``--rt-priority 50 --mlock`` (where the kernel allows them; the
daemon says what it got), firmware_sim at SCHED_FIFO one below.  Every minute the
script prints the daemon's resident memory (VmRSS), the size of its log directory, and from the
daemon's own per-second ``loop`` events: the minute's overruns and the worst p50 / p99 / max
period error.  At the end: the RSS growth after the first minute (goal ≤ 1 MB), the largest
log directory seen (bounded by the rotation: 2 × (backups + 1) × max_bytes), and how the run
ended.  Ctrl-C ends it early with the table so far.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

from firmware_sim.process import FirmwareProcess

sys.path.insert(0, str(Path(__file__).resolve().parent))
from process_faults import _gait


def _rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _size_mib(directory: Path) -> float:
    return sum(p.stat().st_size for p in directory.rglob("*") if p.is_file()) / 2**20


def _loop_events(path: Path, seen: int) -> tuple[list[dict[str, float]], int]:
    if not path.exists():
        return [], seen
    lines = path.read_text().splitlines()
    events = [json.loads(line) for line in lines[seen:] if line.strip()]
    return [e for e in events if e.get("kind") == "loop"], len(lines)


def _print_minute(minute: int, kib: int, size: float, loops: list[dict[str, float]]) -> None:
    overruns = sum(int(e["overruns"]) for e in loops)
    p50 = max((e["period_error_p50_us"] for e in loops), default=float("nan"))
    p99 = max((e["period_error_p99_us"] for e in loops), default=float("nan"))
    worst = max((e["period_error_max_us"] for e in loops), default=float("nan"))
    print(
        f"{minute:>4} {kib / 1024:>8.1f} {size:>9.1f} {overruns:>8} "
        f"{p50:>7.1f} {p99:>7.1f} {worst:>8.1f}",
        flush=True,
    )


def _realtime(pid: int, priority: int) -> str:
    """Every thread of ``pid`` to SCHED_FIFO ``priority`` where allowed; what it got, in words."""
    if priority < 1:
        return "normal scheduling"
    chrt = ["chrt", "--all-tasks", "--fifo", "--pid", str(priority), str(pid)]
    done = subprocess.run(chrt, check=False, capture_output=True, text=True)
    if done.returncode != 0:
        return f"normal scheduling ({done.stderr.strip() or 'chrt failed'})"
    return f"SCHED_FIFO {priority}"


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--log-dir", type=Path, help="the daemon's --log-dir (default: a temp)")
    parser.add_argument(
        "--cpu",
        type=int,
        help="pin firmware_sim and the daemon to this CPU: a stall of that CPU then stops the "
        "simulated actuators with the executor, as a stall of a whole machine would",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=50,
        help="the daemon's SCHED_FIFO priority, as onboard/systemd/ runs it (default 50; 0: "
        "normal scheduling); firmware_sim, the stand-in for the actuators' own hardware, gets "
        "one less where allowed",
    )
    parser.add_argument(
        "--no-mlock", action="store_true", help="do not lock the daemon's memory (the unit does)"
    )
    return parser.parse_args()


def main() -> int:
    args = _arguments()
    work = Path(tempfile.mkdtemp(prefix="soak-"))
    logs = args.log_dir or work / "logs"
    gait, keys = _gait(work, duration="periodic")
    channel = f"@soak-{uuid.uuid4().hex[:12]}"
    firmware = FirmwareProcess(
        ["--robot", "eels", "--plant", "ideal", "--interface", "unixcan", "--channel", channel],
        nice=-10,
        cpus=None if args.cpu is None else {args.cpu},
    )
    firmware.start()
    firmware_policy = _realtime(firmware.pid, args.rt_priority - 1)
    command = [sys.executable, "-m", "onboard", "run", str(gait), "--keys", str(keys)]
    command += ["--robot", "eels", "--interface", "unixcan", "--channel", channel]
    command += ["--duration", str(args.minutes * 60), "--log-dir", str(logs)]
    if args.cpu is not None:
        command += ["--cpu", str(args.cpu)]
    if args.rt_priority > 0:
        command += ["--rt-priority", str(args.rt_priority)]
    if not args.no_mlock:
        command += ["--mlock"]
    onboard = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    print(
        f"soak: {args.minutes:g} min at 100 Hz; firmware_sim pid {firmware.pid} (nice "
        f"{firmware.niceness}, {firmware_policy}), onboard pid {onboard.pid} "
        f"({' '.join(command[command.index('--duration') + 4 :]) or 'no real-time options'}); "
        f"logs in {logs}",
        flush=True,
    )
    print(
        f"{'min':>4} {'RSS MiB':>8} {'logs MiB':>9} {'overruns':>8} "
        f"{'p50 µs':>7} {'p99 µs':>7} {'max µs':>8}",
        flush=True,
    )
    rss: list[int] = []
    largest_logs, seen, minute = 0.0, 0, 0
    started = time.monotonic()
    try:
        while onboard.poll() is None:
            boundary = started + 60 * (minute + 1)
            while onboard.poll() is None and time.monotonic() < boundary:  # a short run ends early
                time.sleep(min(1.0, max(0.0, boundary - time.monotonic())))
            minute += 1
            if onboard.poll() is not None:
                break
            kib = _rss_kib(onboard.pid) or 0
            rss.append(kib)
            size = _size_mib(logs)
            largest_logs = max(largest_logs, size)
            loops, seen = _loop_events(logs / "events.jsonl", seen)
            _print_minute(minute, kib, size, loops)
    except KeyboardInterrupt:
        onboard.terminate()
    finally:
        if onboard.poll() is None:
            onboard.terminate()
        _, err = onboard.communicate(timeout=60)
        firmware.stop()
    for line in firmware.lines[-3:]:
        print(line)
    growth = (max(rss[1:]) - rss[0]) / 1024 if len(rss) > 1 else float("nan")
    print(
        f"RSS growth after the first minute: {growth:+.2f} MiB (goal ≤ 1 MiB); largest log "
        f"directory {largest_logs:.1f} MiB; onboard exit {onboard.returncode}"
        + (f": {err.decode().strip().splitlines()[-1]}" if err.strip() else "")
    )
    if args.log_dir is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if onboard.returncode == 0 and growth <= 1.0 else 1


if __name__ == "__main__":
    sys.exit(main())
