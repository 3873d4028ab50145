#!/usr/bin/env python3
"""firmware_sim speed: command handling, added latency, and the plants' share of real time.

    .venv/bin/python benchmarks/fwsim_speed.py            # virtual bus, in one process
    python3 tools/vcan/run.py -- $PWD/.venv/bin/python benchmarks/fwsim_speed.py --vcan

Rows:
* commands handled/s: frames pushed through ``FirmwareSim.handle`` (decode, PD state update,
  reply encode and send) for 20 nodes, and the time per command (the latency the simulated
  firmware adds before its reply is on the bus);
* round trip (vcan only): a host process sends one command and waits for the reply, median and
  99th percentile, with snakegait-fwsim running as its own process;
* plant share of real time: wall seconds per simulated second of ``FirmwareSim.step`` (20 node
  torque laws + the plant) at the plant's rate.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants import IdealPlant
from shared.mit import ENTER_MOTOR_MODE, MitRanges, encode_commands
from shared.robot import load_robot

ROBOT = load_robot("eels")


def handling(frames: int = 20_000) -> tuple[float, float]:
    channel = f"bench-{uuid.uuid4()}"
    with (
        can.Bus(interface="virtual", channel=channel) as bus,
        can.Bus(interface="virtual", channel=channel) as sink,
    ):
        sim = FirmwareSim(ROBOT, bus, IdealPlant(ROBOT))
        ranges = MitRanges.for_robot(ROBOT)
        for can_id in ROBOT.can_ids():
            sim.handle(
                can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
            )
        payload = encode_commands(0.1, 0.0, 1000.0, 50.0, 0.0, ranges)
        messages = [
            can.Message(arbitration_id=can_id, data=frame.tobytes(), is_extended_id=False)
            for can_id, frame in zip(ROBOT.can_ids(), payload, strict=True)
        ]
        start = time.perf_counter()
        for k in range(frames):
            sim.handle(messages[k % len(messages)])
            if k % 1000 == 999:
                while sink.recv(timeout=0.0) is not None:
                    pass
        elapsed = time.perf_counter() - start
    return frames / elapsed, elapsed / frames * 1e6


def plant_share(plant_name: str, seconds: float = 5.0) -> float:
    if plant_name == "ideal":
        plant, dt = IdealPlant(ROBOT), 0.001
    else:
        from firmware_sim.plants.mujoco_plant import MujocoPlant  # noqa: PLC0415 (optional)

        plant = MujocoPlant(ROBOT)
        dt = plant.timestep
    with can.Bus(interface="virtual", channel=f"plant-{uuid.uuid4()}") as bus:
        sim = FirmwareSim(ROBOT, bus, plant, physics_dt=dt)
        for can_id in ROBOT.can_ids():
            sim.handle(
                can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
            )
        steps = round(seconds / dt)
        start = time.perf_counter()
        for _ in range(steps):
            sim.step()
        return (time.perf_counter() - start) / seconds


def round_trip(channel: str, samples: int = 2000) -> tuple[float, float]:
    fwsim = Path(sys.executable).parent / "snakegait-fwsim"
    process = subprocess.Popen(
        [str(fwsim), "--robot", "eels", "--interface", "socketcan", "--channel", channel],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        process.stdout.readline()
        ranges = MitRanges.for_robot(ROBOT)
        frame = encode_commands(0.0, 0.0, 0.0, 0.0, 0.0, ranges)[0].tobytes()
        times = []
        with can.Bus(interface="socketcan", channel=channel) as host:
            host.send(can.Message(arbitration_id=1, data=ENTER_MOTOR_MODE, is_extended_id=False))
            host.recv(timeout=2.0)
            for _ in range(samples):
                start = time.perf_counter()
                host.send(can.Message(arbitration_id=1, data=frame, is_extended_id=False))
                if host.recv(timeout=1.0) is None:
                    continue
                times.append(time.perf_counter() - start)
        times.sort()
        return statistics.median(times) * 1e6, times[int(0.99 * len(times))] * 1e6
    finally:
        process.terminate()
        process.wait(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vcan", action="store_true", help="also measure a round trip on vcan0")
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, python "
        f"{platform.python_version()}; 20 nodes ({ROBOT.name})"
    )
    rate, per = handling()
    print(f"{'virtual bus: commands handled/s':<44} {rate:>10.0f}")
    print(f"{'virtual bus: firmware time per command (µs)':<44} {per:>10.1f}")
    for plant in ("ideal", "mujoco"):
        share = plant_share(plant)
        print(f"{f'{plant} plant: wall s per simulated s':<44} {share:>10.3f}")
    if args.vcan:
        median, p99 = round_trip("vcan0")
        print(f"{'vcan round trip, median (µs)':<44} {median:>10.0f}")
        print(f"{'vcan round trip, 99th percentile (µs)':<44} {p99:>10.0f}")


if __name__ == "__main__":
    main()
