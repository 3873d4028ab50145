"""SIGKILL the onboard daemon at random points of its lifecycle; the actuators must end safe.

    .venv/bin/python benchmarks/process_faults.py [--trials 100] [--seed 0]

Each trial: firmware_sim (ideal plant) in its own process on a fresh ``unixcan`` channel;
``snakegait-onboard run`` of a certified gait (0.5 s ramps, 1 s of RUNNING) in another, with a log
directory; SIGKILL at a uniformly drawn instant between its start and its natural end; 1 s later
firmware_sim is stopped and reports every node's final mode.  A trial passes when every node is
in ``damping`` (its CAN watchdog took it there: 100 ms without a command) or ``rest`` (killed
before motor mode, or after FD), none is left in ``motor``; and a restart on the same log
directory refuses to arm (exit 2) until ``--acknowledge-fault``.  Prints the state each kill
landed in, the outcome counts per state, and the pass count.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

from fault_properties import with_bound_certificate  # this folder's, beside this script

from firmware_sim.process import FirmwareProcess
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from shared.robot import description_hash, load_robot

STATES = ("IDLE", "ARMED", "RAMP_IN", "RUNNING", "RAMP_OUT")


def _gait(work: Path, duration: float | str = 1.0) -> tuple[Path, Path]:
    """A small certified EELS gait (a sine per joint; ``duration`` s of RUNNING, or
    ``"periodic"``), signed by a key trusted in ``work``."""
    robot = load_robot("eels")
    joints = [
        {
            "joint": joint.name,
            "offset": 0.0,
            "components": [{"amplitude": 0.3, "frequency_hz": 0.5, "phase": 0.6 * (n % 10)}],
        }
        for n, joint in enumerate(robot.joints)
    ]
    data = {
        "schema_version": 1,
        "gait_id": "kill-test",
        "robot": {"name": robot.name, "description_hash": description_hash(robot)},
        "form": {"kind": "fourier", "joints": joints},
        "duration": duration,
        "ramp_in": 0.5,
        "ramp_out": 0.5,
        "provenance": {"created_at": "2026-12-15T00:00:00Z", "code_version": "bench"},
    }
    data = with_bound_certificate(data)
    key = generate_key()
    write_key_pair(key, work / "keys", "bench")
    (work / "keys" / "bench.key").unlink()
    gait = work / "gait.json"
    gait.write_text(json.dumps(data))
    sign_gait(gait, key)
    return gait, work / "keys"


def trial(work: Path, gait: Path, keys: Path, rng: random.Random) -> dict[str, object]:
    channel = f"@kill-{uuid.uuid4().hex[:12]}"
    logs = work / f"logs-{uuid.uuid4().hex[:8]}"
    firmware = FirmwareProcess(
        ["--robot", "eels", "--plant", "ideal", "--interface", "unixcan", "--channel", channel]
    )
    firmware.start()
    state = "IDLE"
    try:
        command = [sys.executable, "-m", "onboard", "run", str(gait), "--keys", str(keys)]
        command += ["--robot", "eels", "--interface", "unixcan", "--channel", channel]
        command += ["--log-dir", str(logs)]
        onboard = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, bufsize=1)
        assert onboard.stdout is not None
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(iter(onboard.stdout.readline, "")))
        reader.start()
        time.sleep(rng.uniform(0.2, 3.2))  # its whole run takes about 3 s from launch
        killed = onboard.poll() is None
        if killed:
            onboard.kill()
        onboard.wait(timeout=10)
        reader.join(timeout=10)
        onboard.stdout.close()
        for line in lines:
            if match := re.search(r"-> (\w+) \(", line):
                state = match.group(1)
        time.sleep(1.0)  # ten watchdog timeouts
    finally:
        firmware.stop()
    summary = "\n".join(firmware.lines)
    modes = dict(re.findall(r"(\w+) ×(\d+)", summary.split("final modes:")[-1].splitlines()[0]))
    in_motor = int(modes.get("motor", 0))
    refused = None
    if killed:  # a restart on the same log directory must refuse to arm
        restart = subprocess.run(command, capture_output=True, text=True, check=False)
        refused = restart.returncode == 2 and "--acknowledge-fault" in restart.stderr
    ok = in_motor == 0 and (refused or not killed or state == "IDLE")
    return {"state": state if killed else "ended", "modes": modes, "refused": refused, "ok": ok}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="process-faults-"))
    rng = random.Random(args.seed)
    outcomes: Counter[tuple[str, bool]] = Counter()
    passed = 0
    started = time.monotonic()
    try:
        gait, keys = _gait(work)
        for number in range(1, args.trials + 1):
            result = trial(work, gait, keys, rng)
            passed += bool(result["ok"])
            outcomes[(str(result["state"]), bool(result["ok"]))] += 1
            print(
                f"{number:>3}  killed in {result['state']:<9} final modes {result['modes']}  "
                f"restart refused until acknowledged: {result['refused']}"
                f"{'' if result['ok'] else '  FAIL'}",
                flush=True,
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"\n{'killed in':<10} {'pass':>5} {'fail':>5}")
    for state in (*STATES, "ended"):
        print(f"{state:<10} {outcomes[(state, True)]:>5} {outcomes[(state, False)]:>5}")
    wall = time.monotonic() - started
    print(f"passed {passed} of {args.trials} in {wall:.0f} s (no node left in motor mode; a")
    print("restart after a kill refuses to arm until --acknowledge-fault)")
    return 0 if passed == args.trials else 1


if __name__ == "__main__":
    sys.exit(main())
