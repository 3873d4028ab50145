"""``snakegait-onboard``: the robot-side command line."""

from __future__ import annotations

import argparse
import ctypes
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

import numpy as np

from onboard.executor import Executor, ExecutorConfig, ExecutorConfigError, FaultError
from onboard.faultrecord import RunRecord
from onboard.logs import RunLog
from onboard.sdnotify import Notifier
from onboard.steering import choose_start, predicted_start_errors
from onboard.verify import verify_gait_file
from shared import __version__
from shared.canbus import BusOpenError, add_bus_arguments, open_bus
from shared.errors import SnakegaitError, printable
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription, bundled_robots, describe, load_robot
from shared.steering import wrap_angle


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakegait-onboard",
        description=(
            "Run certified, signed snakegait gaits on the robot over SocketCAN. `verify` checks "
            "a gait file the way `run` will before anything reaches the bus; `robot` shows the "
            "description the daemon drives; `run` executes a verified gait over CAN."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    verify = commands.add_parser(
        "verify",
        help="check that a gait is signed, certified and safe for this robot",
        description=(
            "Verify GAIT against GAIT.minisig and the trusted keys in --keys, parse it, match "
            "its robot and description hash, and re-derive its bounds against the robot's "
            "limits. Prints the gait id, form, K and bounds; on any failure one line and exit 2."
        ),
    )
    verify.add_argument("gait", type=Path, help="gait .json (its .minisig beside it)")
    verify.add_argument("--keys", type=Path, required=True, help="directory of trusted *.pub")
    verify.add_argument(
        "--robot", required=True, help=f"bundled name ({', '.join(bundled_robots())}) or a .toml"
    )
    run = commands.add_parser(
        "run",
        help="verify a gait, then run it over CAN until it ends or SIGTERM",
        description=(
            "Verify GAIT exactly as `verify` does (nothing is sent if that fails: exit 2), arm "
            "the actuators, ramp in, run the gait, ramp out and stop. SIGTERM/SIGINT: ramp out "
            "then stop (exit 0); a second signal: immediate safe stop. A fault: damping, FD, "
            "exit 1 with the reason."
        ),
    )
    run.add_argument("gait", type=Path, help="gait .json (its .minisig beside it)")
    run.add_argument("--keys", type=Path, required=True, help="directory of trusted *.pub")
    run.add_argument("--robot", required=True, help="bundled name or a .toml")
    add_bus_arguments(run, channel="can0")
    run.add_argument(
        "--rate-hz",
        type=float,
        help="command rate; it must be the robot description's [control] command_rate_hz, "
        "the rate its gaits are certified at (default: that rate); any other is refused",
    )
    run.add_argument(
        "--spin-us",
        type=float,
        default=1000.0,
        help="µs to busy-wait before each deadline instead of sleeping, at most a fifth of the "
        "period (default 1000): trades that much CPU for on-time cycles",
    )
    steer = run.add_argument_group(
        "steering",
        "a gait with a steering block (schema 2) on a robot with an IMU steers on heading by "
        "default: it holds the gait's line, as the chassis heading was at arming",
    )
    steer.add_argument(
        "--heading",
        type=float,
        default=0.0,
        metavar="DEG",
        help="travel this many degrees counter-clockwise of the gait's line (default 0: the "
        "line itself)",
    )
    steer.add_argument(
        "--turn",
        action="append",
        default=[],
        type=_turn,
        metavar="DEG@S",
        help="a commanded heading change: DEG counter-clockwise, S seconds after the ramp-in "
        "began (repeat for more), e.g. --turn 90@15",
    )
    steer.add_argument(
        "--waypoint",
        action="append",
        default=[],
        type=_waypoint,
        metavar="X,Y",
        help="steer through this point, m: X along the gait's line (as --heading turns it) "
        "at arming, Y to its left, from where the robot starts; repeat for a route, e.g. "
        "--waypoint 5,0 --waypoint 5,-5. Each is planned on the gait's calibrated turning "
        "circles (a corner tighter than the gait turns is looped round to). Needs position "
        "fixes ([pose]) or a block that dead-reckons; the route must fit the gait's "
        "certified span",
    )
    steer.add_argument(
        "--start",
        action="append",
        default=[],
        type=Path,
        metavar="GAIT",
        help="another start of the same motion (signed and certified like GAIT, its steering "
        "block with a start_error: snakegait-studio steer --mirror makes GAIT's mirror image, "
        "whose ramp-in turns the body the other way); repeatable. Each is verified before "
        "anything is sent, and the one whose heading error when RUNNING begins, its "
        "start_error plus --heading (with --waypoint: the first waypoint's bearing), is "
        "smallest runs",
    )
    steer.add_argument(
        "--no-steer",
        action="store_true",
        help="run the formula open-loop (refused for a gait that requires steering)",
    )
    span = run.add_mutually_exclusive_group()
    span.add_argument("--duration", type=float, help="seconds of RUNNING (default: the gait's)")
    span.add_argument("--cycles", type=int, help="control cycles of RUNNING instead of seconds")
    run.add_argument(
        "--log-dir",
        type=Path,
        help="can.log (candump) and events.jsonl, rotated; and last-run.json, the record that "
        "keeps a run after a FAULT (or a killed run) from arming until acknowledged",
    )
    run.add_argument(
        "--acknowledge-fault",
        action="store_true",
        help="the previous run's FAULT (or unfinished run) in --log-dir has been inspected: "
        "move its record aside and arm",
    )
    run.add_argument("--rt-priority", type=int, metavar="N", help="SCHED_FIFO priority 1-99")
    run.add_argument("--cpu", type=int, metavar="K", help="pin the process to CPU K")
    run.add_argument("--mlock", action="store_true", help="lock all memory (mlockall)")

    robot = commands.add_parser(
        "robot",
        help="print a robot description's joints, limits and CAN IDs",
        description="Print the joint table of a robot description (bundled name or TOML path).",
    )
    robot.add_argument(
        "robot", help=f"bundled name ({', '.join(bundled_robots())}) or a path to a .toml"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "robot":
            print(describe(load_robot(args.robot)))
        elif args.command == "verify":
            report = verify_gait_file(args.gait, args.keys, load_robot(args.robot))
            print(report.summary())
        elif args.command == "run":
            return run_gait(args)
    except SnakegaitError as exc:
        print(f"snakegait-onboard: {printable(str(exc))}", file=sys.stderr)  # always one line
        return 2
    return 0


def _turn(text: str) -> tuple[float, float]:
    """``DEG@S`` → (s, rad)."""
    degrees, _, seconds = text.partition("@")
    try:
        return float(seconds), math.radians(float(degrees))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give DEG@S, e.g. 90@15") from None


def _waypoint(text: str) -> tuple[float, float]:
    """``X,Y`` → (m, m)."""
    x, _, y = text.partition(",")
    try:
        point = float(x), float(y)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give X,Y in m, e.g. 5,-5") from None
    if not all(math.isfinite(c) for c in point):
        raise argparse.ArgumentTypeError(f"{text!r}: X and Y must be finite")
    return point


def steering_line(gait: GaitFile, robot: RobotDescription, config: ExecutorConfig) -> str:
    """How this run will steer, in one line; raises ExecutorConfigError where it cannot run."""
    block = gait.steering
    if block is None:
        return "open-loop (the gait has no steering block)"
    if block.required and (not config.steer or robot.imu is None):
        why = "--no-steer" if not config.steer else f"{robot.name} has no IMU"
        raise ExecutorConfigError(f"gait {gait.gait_id} requires steering, and {why}")
    if not config.steer:
        return "open-loop (--no-steer)"
    if robot.imu is None:
        if config.waypoints:
            raise ExecutorConfigError(f"--waypoint: {robot.name} names no IMU, so it cannot steer")
        return f"open-loop ({robot.name} names no IMU)"
    if config.waypoints and robot.pose is None and not block.dead_reckoning:
        raise ExecutorConfigError(
            f"--waypoint: {robot.name} names no position source ([pose]) and the gait's "
            "steering block does not dead-reckon, so nothing would say where the robot is"
        )
    route = f", through {len(config.waypoints)} waypoints" if config.waypoints else ""
    return (
        f"steering on heading: the gait's line {math.degrees(config.heading_offset):+.1f}°, "
        f"|u| ≤ {block.u_max:g}, IMU on link {robot.imu.link} (CAN {robot.imu.can_id:#x})"
        f"{route}"
    )


def choose_start_file(
    paths: Sequence[Path],
    gaits: Sequence[GaitFile],
    robot: RobotDescription,
    config: ExecutorConfig,
) -> tuple[int, str | None]:
    """Which of ``gaits`` (the run's gait, then its ``--start`` alternatives) runs, and a line
    saying why (None for a single gait): ``onboard.steering.choose_start`` on their blocks'
    ``start_error`` and the way the run first goes (``--heading``, or its first waypoint).
    Raises ExecutorConfigError where starts cannot be chosen (no steering this run, or a
    start without a measured start_error)."""
    if len(gaits) == 1:
        return 0, None
    if not config.steer or robot.imu is None:
        why = "--no-steer" if not config.steer else f"{robot.name} names no IMU"
        raise ExecutorConfigError(f"--start: starts are chosen for steering, and {why}")
    errors = []
    for path, gait in zip(paths, gaits, strict=True):
        block = gait.steering
        if block is None or block.start_error is None:
            raise ExecutorConfigError(
                f"--start: {path.name} has no steering block with a start_error, so nothing "
                "says where its ramp-in leaves the robot (steer it afresh: snakegait-studio steer)"
            )
        errors.append(block.start_error)
    # The way the robot must first go, from the gait's line: --heading, or with a route the
    # bearing of its first waypoint (in the frame --heading turns).
    offset, towards = config.heading_offset, "the line"
    if config.waypoints:
        x, y = config.waypoints[0]
        offset, towards = offset + math.atan2(y, x), "the first waypoint"
    chosen = choose_start(errors, offset)
    predicted = ", ".join(
        f"{path.name} {math.degrees(error):+.1f}°"
        for path, error in zip(paths, predicted_start_errors(errors, offset), strict=True)
    )
    return chosen, (
        f"start: {paths[chosen].name}, of {len(gaits)} (heading error when RUNNING begins, "
        f"predicted for {towards} at {math.degrees(wrap_angle(offset)):+.1f}°: {predicted})"
    )


def run_gait(args: argparse.Namespace) -> int:
    """``run``: verify, open the bus, arm, run; signals end it gracefully, twice immediately."""
    robot = load_robot(args.robot)
    config = ExecutorConfig(
        rate_hz=args.rate_hz,
        spin=args.spin_us * 1e-6,
        steer=not args.no_steer,
        heading_offset=math.radians(args.heading),
        turns=tuple(sorted(args.turn)),
        waypoints=tuple(args.waypoint),
    )
    if config.rate_hz is not None and config.rate_hz != robot.control.command_rate_hz:
        raise ExecutorConfigError(
            f"--rate-hz {config.rate_hz:g}: {robot.name}'s gaits are certified at "
            f"{robot.control.command_rate_hz:g} Hz ([control] command_rate_hz), "
            "and run at no other rate"
        )
    # Every start verified before the bus is even opened; then the one that runs chosen.
    paths = [args.gait, *args.start]
    reports = [verify_gait_file(path, args.keys, robot) for path in paths]
    chosen, line = choose_start_file(paths, [r.gait for r in reports], robot, config)
    report = reports[chosen]
    print(report.summary().splitlines()[0], flush=True)
    if line is not None:
        print(f"snakegait-onboard: {line}", flush=True)
    print(f"snakegait-onboard: {steering_line(report.gait, robot, config)}", flush=True)
    record = RunRecord(args.log_dir) if args.log_dir else None
    if record is not None and (line := record.check(args.acknowledge_fault)) is not None:
        print(f"snakegait-onboard: {line}", flush=True)
    for line in apply_realtime_options(args.rt_priority, args.cpu, args.mlock):
        print(f"snakegait-onboard: {line}", flush=True)
    signals: list[int] = []

    def on_signal(signum: int, frame: FrameType | None) -> None:
        signals.append(signum)

    # Restored on the way out, so a caller running this in its own process (the tests) gets
    # its Ctrl-C back.
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _run_on_bus(args, robot, config, report.gait, signals, record)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run_on_bus(
    args: argparse.Namespace,
    robot: RobotDescription,
    config: ExecutorConfig,
    gait: GaitFile,
    signals: list[int],
    record: RunRecord | None,
) -> int:
    try:
        bus = open_bus(args.interface, args.channel)
    except BusOpenError as exc:
        print(f"snakegait-onboard: {exc}", file=sys.stderr)
        return 2
    log = RunLog(args.log_dir, channel=args.channel) if args.log_dir else None
    systemd = Notifier()

    def on_event(kind: str, line: str) -> None:
        print(line, flush=True)
        if log is not None:
            log.event(kind, text=line)

    housekeeping = _Housekeeping(log, systemd)
    executor = Executor(
        robot,
        gait,
        bus,
        config,
        on_event=on_event,
        frame_sink=log.frame if log is not None else None,
        on_cycle=housekeeping,
    )
    code, stopped = 0, "the gait's run is complete"
    if record is not None:
        record.running()  # until this run ends cleanly, a restart must be acknowledged
    try:
        executor.arm()
        systemd.notify("READY=1")
        executor.run(
            duration=args.cycles * executor.dt if args.cycles is not None else args.duration,
            stop=lambda: bool(signals),
            abort=lambda: "second signal: immediate safe stop" if len(signals) > 1 else None,
        )
        if signals:
            stopped = f"{signal.Signals(signals[0]).name}: ramped out on request"
    except FaultError as exc:  # arm() and run() have taken the safe stop already
        print(f"snakegait-onboard: FAULT: {exc}", file=sys.stderr, flush=True)
        if log is not None:
            log.event("fault", reason=str(exc))
        code, stopped = 1, f"FAULT: {exc}"
        if record is not None:
            record.fault(str(exc))
    else:
        if record is not None:
            record.clean()
    finally:
        systemd.notify("STOPPING=1")
        bus.shutdown()
        s = executor.stats
        summary = (
            f"{s.cycles} cycles, {s.overruns} overruns (worst {s.worst_lateness * 1000:.2f} ms "
            f"late), {s.clamps} clamps, final state {executor.state.value}; stopped: {stopped}"
        )
        print(f"snakegait-onboard: {summary}", flush=True)
        if log is not None:
            log.event(
                "summary",
                text=summary,
                cycles=s.cycles,
                overruns=s.overruns,
                clamps=s.clamps,
                state=executor.state.value,
                stopped=stopped,
            )
            log.close()
        systemd.close()
    return code


class _Housekeeping:
    """Once a second: pet systemd's watchdog and log the loop statistics; when the run steers,
    each controller update's state as a ``steer`` event (u, heading error, reference; a few a
    second), which the rerun view plots."""

    def __init__(self, log: RunLog | None, systemd: Notifier) -> None:
        self.log, self.systemd = log, systemd
        self.next = time.monotonic() + 1.0
        self.cycles = self.overruns = 0
        self._steered = -1

    def _steering(self, executor: Executor) -> None:
        steerer = executor.steerer
        if self.log is None or steerer is None or steerer.reference is None:
            return
        if steerer.cycles == self._steered or steerer.cycles % steerer.steering.update_every != 1:
            return
        self._steered = steerer.cycles
        self.log.event(
            "steer",
            t=executor.clock(),
            u=round(executor.u, 6),
            heading_error=round(steerer.error, 6) if math.isfinite(steerer.error) else None,
            reference=round(steerer.reference, 6),
            let_go=steerer.let_go,
        )

    def __call__(self, executor: Executor) -> None:
        self._steering(executor)
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + 1.0
        self.systemd.notify("WATCHDOG=1")
        s = executor.stats
        if self.log is not None:
            # The last second's cycle-to-cycle period error: one percentile call a second.
            errors = np.abs(executor.period_errors(s.cycles - self.cycles + 1)) * 1e6
            p50, p99 = np.percentile(errors, [50, 99]) if errors.size else (0.0, 0.0)
            self.log.event(
                "loop",
                state=executor.state.value,
                cycles=s.cycles - self.cycles,
                overruns=s.overruns - self.overruns,
                worst_late_ms=s.worst_lateness * 1000,
                period_error_p50_us=round(float(p50), 1),
                period_error_p99_us=round(float(p99), 1),
                period_error_max_us=round(float(errors.max()), 1) if errors.size else 0.0,
                clamps=s.clamps,
            )
        self.cycles, self.overruns = s.cycles, s.overruns


def apply_realtime_options(priority: int | None, cpu: int | None, lock: bool) -> list[str]:
    """Apply the opt-in real-time settings; returns one report line per setting (or refusal)."""
    report = []
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            report.append(f"SCHED_FIFO priority {priority}")
        except (OSError, ValueError) as exc:
            report.append(f"SCHED_FIFO priority {priority} refused: {exc}")
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            report.append(f"pinned to CPU {cpu}")
        except (OSError, ValueError) as exc:
            report.append(f"CPU {cpu} affinity refused: {exc}")
    if lock:
        libc = ctypes.CDLL(None, use_errno=True)
        mcl_current, mcl_future = 1, 2
        if libc.mlockall(mcl_current | mcl_future) == 0:
            report.append("memory locked (mlockall)")
        else:
            report.append(f"mlockall refused: {os.strerror(ctypes.get_errno())}")
    if not report:
        report.append("real-time options: none (see --rt-priority, --cpu, --mlock)")
    return report
