"""``snakegait-fwsim``: simulated MIT actuators on a CAN bus, until SIGTERM or SIGINT."""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import threading
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

import can

from firmware_sim.bus import FirmwareSim, Plant
from firmware_sim.faults import FaultInjector, load_faults
from firmware_sim.imu import ImuErrors
from firmware_sim.monitor import BusMonitor, Record
from firmware_sim.plants import IdealPlant
from firmware_sim.pose import PoseErrors
from shared import __version__
from shared.canbus import BusOpenError, add_bus_arguments, open_bus
from shared.errors import SnakegaitError
from shared.robot import RobotDescription, bundled_robots, load_robot


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakegait-fwsim",
        description=(
            "Simulated MIT-protocol actuator firmware: one node per joint of the robot on one "
            "python-can bus, moving an ideal or a MuJoCo plant in real time. Prints a ready "
            "line, runs until SIGTERM/SIGINT, then shuts the bus down and exits 0."
        ),
        epilog=(
            "example: snakegait-fwsim --robot eels --plant mujoco --interface socketcan "
            "--channel vcan0 --faults faults.toml --monitor bus.jsonl"
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument(
        "--robot", required=True, help=f"bundled name ({', '.join(bundled_robots())}) or a .toml"
    )
    parser.add_argument(
        "--plant",
        choices=("ideal", "mujoco"),
        default="ideal",
        help="ideal: independent joint inertias at 1 kHz (numpy only); mujoco: the whole robot "
        "at the description's timestep (needs mujoco)",
    )
    add_bus_arguments(parser, channel="vcan0")
    parser.add_argument(
        "--faults", type=Path, help="TOML fault injection (see firmware_sim/faults.py)"
    )
    parser.add_argument("--monitor", type=Path, help="write every decoded frame as JSON lines")
    parser.add_argument(
        "--telemetry", type=Path, help="mujoco plant: ground truth as JSON lines (50 Hz)"
    )
    parser.add_argument(
        "--duration", type=float, help="stop by itself after this many simulated seconds"
    )
    parser.add_argument(
        "--stop-with-parent",
        action="store_true",
        help="stop when the process that started this one goes away (however it ended: a "
        "killed demo or test leaves no simulated actuators running)",
    )
    imu = parser.add_argument_group(
        "IMU",
        "with --plant mujoco and a description that names an IMU, its frames are always on the "
        "bus (firmware_sim/imu.py); these set its errors",
    )
    defaults = ImuErrors()
    imu.add_argument(
        "--imu-noise",
        type=float,
        default=defaults.attitude_noise,
        metavar="RAD",
        help=f"attitude noise, 1σ per axis (default {defaults.attitude_noise:g})",
    )
    imu.add_argument(
        "--imu-rate-noise",
        type=float,
        default=defaults.rate_noise,
        metavar="RAD_S",
        help=f"rate noise, 1σ (default {defaults.rate_noise:g})",
    )
    imu.add_argument(
        "--imu-bias-walk",
        type=float,
        default=defaults.bias_walk,
        metavar="RAD_S_SQRT_S",
        help=f"yaw gyro bias random walk per √s (default {defaults.bias_walk:g}); "
        "the attitude's yaw drifts by its integral",
    )
    imu.add_argument(
        "--imu-latency",
        type=float,
        default=defaults.latency,
        metavar="S",
        help=f"measurement to bus (default {defaults.latency:g})",
    )
    imu.add_argument("--imu-seed", type=int, default=0, help="seed of its errors (default 0)")
    pose = parser.add_argument_group(
        "position source",
        "with --plant mujoco and a description that names a pose source: send the plant's "
        "chassis origin as its fixes (firmware_sim/pose.py), as a localization system would",
    )
    pose_defaults = PoseErrors()
    pose.add_argument("--pose-source", action="store_true", help="send position fixes")
    pose.add_argument(
        "--pose-noise",
        type=float,
        default=pose_defaults.noise,
        metavar="M",
        help=f"1σ per axis (default {pose_defaults.noise:g})",
    )
    pose.add_argument(
        "--pose-latency",
        type=float,
        default=pose_defaults.latency,
        metavar="S",
        help=f"truth to bus (default {pose_defaults.latency:g})",
    )
    parser.add_argument(
        "--physics-hz",
        type=float,
        help="ideal plant integration rate (default 1000; the mujoco plant uses its timestep)",
    )
    return parser


class _JsonLinesMonitor(BusMonitor):
    """A bus monitor that also streams each record to a file."""

    def __init__(self, robot: RobotDescription, out: TextIO) -> None:
        super().__init__(robot)
        self.out = out

    def on_message_received(self, msg: can.Message) -> None:
        flagged = len(self.violations)
        super().on_message_received(msg)
        for violation in self.violations[flagged:]:
            self.out.write(json.dumps({"kind": "violation", "detail": violation}) + "\n")

    def _record(self, msg: can.Message, kind: Any, joint: str | None, values: Any) -> None:
        super()._record(msg, kind, joint, values)
        record: Record = self.records[-1]
        self.out.write(json.dumps(record.__dict__) + "\n")


def _make_plant(robot: RobotDescription, kind: str) -> tuple[Plant, float]:
    if kind == "ideal":
        return IdealPlant(robot), 0.001
    from firmware_sim.plants.mujoco_plant import MujocoPlant  # noqa: PLC0415 (mujoco is optional)

    plant = MujocoPlant(robot)
    return plant, plant.timestep


RECEIVE_BUFFER_BYTES = 8 * 1024 * 1024


def _enlarge_receive_buffer(bus: can.BusABC) -> None:
    """A SocketCAN socket holds only a few hundred frames by default: 20 nodes at 100 Hz fill
    it in a tenth of a second if the simulator is descheduled.  Ask for 8 MiB (FORCE needs
    root; otherwise the kernel caps it at rmem_max)."""
    sock = getattr(bus, "socket", None)
    if not isinstance(sock, socket.socket):
        return
    force = getattr(socket, "SO_RCVBUFFORCE", 33)  # Linux's value; Python may not name it
    for option in (force, socket.SO_RCVBUF):
        try:
            sock.setsockopt(socket.SOL_SOCKET, option, RECEIVE_BUFFER_BYTES)
            return
        except OSError:
            continue


def _setup(
    args: argparse.Namespace,
) -> tuple[RobotDescription, FaultInjector | None, Plant, float]:
    """Everything that can be refused before the bus is opened."""
    robot = load_robot(args.robot)
    faults = FaultInjector(load_faults(args.faults)) if args.faults else None
    if args.telemetry and args.plant != "mujoco":
        raise SnakegaitError("--telemetry needs --plant mujoco (the ideal plant has no pose)")
    plant, dt = _make_plant(robot, args.plant)
    if args.physics_hz is not None:
        if args.plant != "ideal" or args.physics_hz <= 0:
            raise SnakegaitError("--physics-hz needs --plant ideal and a positive rate")
        dt = 1.0 / args.physics_hz
    return robot, faults, plant, dt


def _pose_errors(args: argparse.Namespace) -> PoseErrors | None:
    if not args.pose_source:
        return None
    try:
        return PoseErrors(noise=args.pose_noise, latency=args.pose_latency, seed=args.imu_seed)
    except ValueError as exc:
        raise SnakegaitError(str(exc)) from exc


def _imu_errors(args: argparse.Namespace) -> ImuErrors:
    try:
        return ImuErrors(
            attitude_noise=args.imu_noise,
            rate_noise=args.imu_rate_noise,
            bias_walk=args.imu_bias_walk,
            latency=args.imu_latency,
            seed=args.imu_seed,
        )
    except ValueError as exc:
        raise SnakegaitError(str(exc)) from exc


def _print_summary(robot: RobotDescription, sim: FirmwareSim) -> None:
    for joint, node in zip(robot.joints, sim.nodes, strict=True):
        n = node.counters
        if n.watchdog_trips or n.malformed:
            last = node.events[-1] if node.events else "-"
            print(
                f"snakegait-fwsim: {joint.name}: {n.watchdog_trips} watchdog trips, "
                f"{n.malformed} malformed frames; last event: {last}",
                flush=True,
            )
    modes = Counter(node.mode.value for node in sim.nodes)
    print(
        "snakegait-fwsim: final modes: "
        + ", ".join(f"{mode} ×{count}" for mode, count in sorted(modes.items())),
        flush=True,
    )
    c = sim.counters
    print(
        f"snakegait-fwsim: stopped at t={sim.time:.3f} s: {c.frames} frames in, "
        f"{c.replies_sent} replies ({c.send_errors} failed to send), "
        f"worst lag {sim.behind_s * 1000:.2f} ms",
        flush=True,
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        robot, faults, plant, dt = _setup(args)
        imu_errors = _imu_errors(args)
        pose_errors = _pose_errors(args)
    except (SnakegaitError, ImportError) as exc:
        print(f"snakegait-fwsim: {exc}", file=sys.stderr)
        return 2
    try:
        bus = open_bus(args.interface, args.channel)
    except BusOpenError as exc:
        print(f"snakegait-fwsim: {exc}", file=sys.stderr)
        return 2
    _enlarge_receive_buffer(bus)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    sim = FirmwareSim(
        robot,
        bus,
        plant,
        physics_dt=dt,
        faults=faults,
        imu_errors=imu_errors,
        pose_errors=pose_errors,
    )
    monitor_file = telemetry = None
    try:
        if args.monitor:
            monitor_file = args.monitor.open("w", encoding="utf-8")
            sim.taps.append(_JsonLinesMonitor(robot, monitor_file))
        if args.telemetry:
            from firmware_sim.plants.mujoco_plant import TelemetryWriter  # noqa: PLC0415

            telemetry = TelemetryWriter(args.telemetry)
        writer = telemetry

        def on_step(s: FirmwareSim) -> None:
            if writer is not None:
                writer.maybe_write(s.plant)  # type: ignore[arg-type]
            if args.duration is not None and s.time >= args.duration:
                stop.set()

        runner = threading.Thread(target=sim.run_realtime, args=(stop, on_step), daemon=False)
        runner.start()
        print(
            f"snakegait-fwsim: ready: {robot.n_joints} nodes of {robot.name} on "
            f"{args.interface}:{args.channel}, plant {args.plant} at {1 / dt:.0f} Hz",
            flush=True,
        )
        parent = os.getppid()
        while runner.is_alive():
            runner.join(timeout=0.2)
            if args.stop_with_parent and os.getppid() != parent:
                print("snakegait-fwsim: the parent process has gone: stopping", flush=True)
                stop.set()
    finally:
        stop.set()
        if monitor_file is not None:
            monitor_file.close()
        if telemetry is not None:
            telemetry.close()
        bus.shutdown()
    _print_summary(robot, sim)
    return 0
