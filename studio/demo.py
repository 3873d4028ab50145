"""``snakegait-studio demo``: learned motion → small formula → proved safe → signed → run over CAN.

1. rollout of the robot's committed policy (``studio/zoo/ROBOT/policy.zip``, then the
   residual-action one in ``studio/zoo/ROBOT-residual/``) or the hand-made gait (``--policy
   handmade``, and the last fallback): the first whose distillation certifies is used, and the
   demo says which;
2. distill (fit → certify), then give the formula a calibrated steering block and certify it
   over its whole steering envelope (``snakegait-studio steer``; ``--no-steer`` skips it, and
   a formula whose turn is not monotone in the steering input runs open-loop, the demo says
   why), and sign it with a demo key generated into the output folder;
3. firmware_sim with the MuJoCo plant in a process of its own, and ``snakegait-onboard run`` on
   the signed gait in another — on SocketCAN ``vcan0`` when the kernel has it, else on the
   ``unixcan`` python-can interface (shared/unixcan.py) between the two processes;
4. the bus run (steering on firmware_sim's IMU) measured from firmware_sim's ground truth with
   the same function as the studio's replay (``studio.sim.replay.line_coordinates``), beside
   the steered replay and the open-loop one (``run_demo`` returns them; ``studio.cli.demo``
   prints the table).

Everything goes under ``--out``: rollout.npz, gait.json(.minisig), keys/ (the DEMO secret key),
trusted-keys/ (its public half, what the robot would hold), onboard/ (can.log, events.jsonl),
telemetry.jsonl, summary.json.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import shutil
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from firmware_sim.process import FirmwareProcess, FirmwareProcessError
from onboard.logs import read_can_log, read_events
from shared.errors import GaitFileError, SnakegaitError
from shared.gaitfile import GaitFile, check_gait_for_robot, load_gait, save_gait
from shared.gaitsig import sign_gait
from shared.minisign import generate_key, write_key_pair
from shared.robot import RobotDescription, load_robot
from studio.artefacts import ZOO
from studio.errors import ConfigError, StudioError
from studio.gaits.certify import certify, periodic_span
from studio.gaits.periodic import Form
from studio.gaits.pipeline import (
    DEFAULT_FORM,
    DEFAULT_HARMONIC,
    DEFAULT_K,
    certification_summary,
    distil,
    fit_summary,
    gait_id,
)
from studio.gaits.steering import add_steering
from studio.learn.policy import HANDMADE, policy_in_env
from studio.sim.busrun import bus_metrics
from studio.sim.replay import SteeringRun, replay_gait
from studio.task.rollout import file_hash, load_rollout, record_rollout, save_rollout

VCAN = "vcan0"
# The simulated actuators stand in for hardware, which a busy workstation never slows: favour
# them where the kernel allows it (as root); elsewhere they run at the default priority.
FIRMWARE_NICE = -10
# The steered formula the demo runs when the distilled one does not certify with steering: the
# searched formula of the same learned motion, with its steering block (snakegait-studio steer).
STEERED_FALLBACK = {
    "eels": "eels-smooth-k4h-cma-steer.json",
    "seels": "seels-straight-k2h-cma-steer.json",
}
DEMO_KEY_NOTE = (
    "DEMO KEY made by `snakegait-studio demo`: its secret half is in this folder, unprotected.\n"
    "Never put its public key among a robot's trusted keys.\n"
)


class DemoError(SnakegaitError):
    """The demo could not go on; the message says why."""


def default_sources(robot: RobotDescription) -> list[str]:
    """What the demo distils, in order, until one certifies: the robot's committed policies of
    the paper's formulation — the one trained for a formula first (``zoo/ROBOT-smooth``), then
    ``zoo/ROBOT``; the committed residual-action policy (``zoo/ROBOT-residual``), reported
    beside it in docs/studio.md; then the hand-made gait.  ``zoo/ROBOT-smooth-robust`` (the
    same trained on to keep the line under friction and start-yaw draws) is an option
    (``--policy``): its K = 4 gait certifies only with its sines halved, goes 12.8 m in 20 s
    and ran 0.58-0.73 of that on the bus, where zoo/eels-smooth's runs 1.004 of its replay."""
    names = (f"{robot.name}-smooth", robot.name, f"{robot.name}-residual")
    policies = [ZOO / name / "policy.zip" for name in names]
    return [str(p) for p in policies if p.exists()] + [HANDMADE]


def _say(text: str) -> None:
    print(f"demo: {text}", flush=True)


def vcan_available(channel: str = VCAN) -> bool:
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((channel,))
        return True
    except (AttributeError, OSError):
        return False


def _rollout(robot: RobotDescription, policy: str, out: Path) -> Path:
    path = out / "rollout.npz"
    env, act, policy_hash = policy_in_env(robot, policy)
    rollout = record_rollout(env, act, seed=0, policy_hash=policy_hash)
    save_rollout(rollout, path)
    _say(
        f"rollout of {policy}: {rollout.steps} steps, {rollout.distance[-1]:.2f} m along the "
        f"line, ended: {rollout.meta['end']} -> {path}"
    )
    return path


@dataclass(frozen=True)
class DemoSettings:
    """What ``snakegait-studio demo`` runs (its command-line options)."""

    robot: str = "eels"
    policy: str | None = None  # a policy .zip or "handmade"; None: the robot's default sources
    gait: Path | None = None  # a certified gait file to run as it is (instead of a policy)
    form: Form = DEFAULT_FORM
    k: int = DEFAULT_K
    harmonic: bool = DEFAULT_HARMONIC
    duration: float = 20.0  # s of gait on the bus
    out: Path | None = None  # None: a new ./snakegait-demo-* folder
    steer: bool = True  # give the formula a steering block (False: run it open-loop)


def _distill(
    robot: RobotDescription, rollout_path: Path, args: DemoSettings, duration: float
) -> tuple[GaitFile, str] | str:
    """A certified gait and the text of its summary, or the reasons it was refused."""
    name = gait_id(robot, args.form, args.k, args.harmonic).replace(
        robot.name, f"{robot.name}-demo", 1
    )
    result = distil(
        load_rollout(rollout_path),
        robot,
        form=args.form,
        k=args.k,
        harmonic=args.harmonic,
        duration=duration,
        name=name,
        rollout_hash=file_hash(rollout_path),
    )
    _say(fit_summary(result.gait, result.summary))
    print(certification_summary(result.certification), flush=True)
    if not result.certification.passed:
        return "; ".join(result.certification.reasons[:3])
    return result.gait, fit_summary(result.gait, result.summary)


def _certified_gait(robot: RobotDescription, path: Path) -> tuple[GaitFile, str] | str:
    """A certified gait file for ``robot``, and a line about it; or why it cannot run."""
    try:
        gait = load_gait(path)
    except (OSError, GaitFileError) as exc:
        raise DemoError(f"{path}: {exc}") from exc
    try:
        check_gait_for_robot(gait, robot)
    except GaitFileError as exc:
        return f"{path} is a gait for {gait.robot.name}, not {robot.name} as described: {exc}"
    if gait.certificate is None:
        return f"{path} is not certified (snakegait-studio certify)"
    replay = gait.certificate.replay
    line = (
        f"{path}: {gait.gait_id}, certified replay {replay.distance:.2f} m in "
        f"{replay.duration:.1f} s, lateral divergence {replay.lateral_divergence:.2f} m"
    )
    _say(line)
    return gait, line


@dataclass(frozen=True)
class BusRun:
    interface: str
    onboard_exit: int
    telemetry: Path
    logs: Path
    firmware: str  # how firmware_sim ran: its own process, pid and niceness
    interrupted: bool = False


def bus_choice() -> tuple[str, str, str]:
    """``(interface, channel, description)`` of the bus the demo runs on: kernel ``vcan0``
    where it exists, else python-can's ``unixcan`` between processes (shared/unixcan.py)."""
    if vcan_available():
        return "socketcan", VCAN, f"socketcan {VCAN}"
    channel = f"@snakegait-demo-{uuid.uuid4().hex[:12]}"
    return "unixcan", channel, f"unixcan {channel} (Unix socket between processes)"


def _run_bus(robot: RobotDescription, gait: Path, keys: Path, out: Path, duration: float) -> BusRun:
    """firmware_sim (MuJoCo plant) in a process of its own, then ``snakegait-onboard run`` in
    another; firmware_sim is always ended, whatever happened.  A Ctrl-C reaches the executor,
    which ramps out; the demo waits for it, then ends firmware_sim."""
    interface, channel, description = bus_choice()
    telemetry_path = out / "telemetry.jsonl"
    firmware_args = ["--robot", robot.name, "--plant", "mujoco", "--interface", interface]
    firmware_args += ["--channel", channel, "--telemetry", str(telemetry_path)]
    firmware = FirmwareProcess(firmware_args, log=out / "fwsim.log", nice=FIRMWARE_NICE)
    try:
        firmware.start()
    except FirmwareProcessError as exc:
        raise DemoError(str(exc)) from exc
    interrupted = False
    try:
        _say(
            f"firmware_sim runs in its own process (pid {firmware.pid}, nice "
            f"{firmware.niceness}) on {description}"
        )
        onboard = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "onboard",
                *_onboard_args(robot, gait, keys, out, duration, interface, channel),
            ]
        )
        while True:
            try:
                code = onboard.wait()
                break
            except KeyboardInterrupt:
                interrupted = True  # the executor got the same SIGINT: it is ramping out
                _say("interrupted: waiting for the executor's ramp-out (again: immediate stop)")
    finally:
        firmware.stop()
    return BusRun(
        description,
        code,
        telemetry_path,
        out / "onboard",
        f"own process (pid {firmware.pid}, nice {firmware.niceness})",
        interrupted,
    )


def _onboard_args(
    robot: RobotDescription,
    gait: Path,
    keys: Path,
    out: Path,
    duration: float,
    interface: str,
    channel: str,
) -> list[str]:
    return [
        "run",
        str(gait),
        "--keys",
        str(keys),
        "--robot",
        robot.name,
        "--interface",
        interface,
        "--channel",
        channel,
        "--duration",
        f"{duration}",
        "--log-dir",
        str(out / "onboard"),
    ]


def _gait_to_run(
    robot: RobotDescription, args: DemoSettings, duration: float, out: Path
) -> tuple[GaitFile, str]:
    """The first source (``--gait``, ``--policy``, else :func:`default_sources`) that gives a
    certified gait: a gait file as it is, a policy or ``handmade`` rolled out and distilled.
    Returns the gait and its source; raises DemoError when none does."""
    candidates = (
        [str(args.gait)]
        if args.gait is not None
        else [args.policy]
        if args.policy
        else default_sources(robot)
    )
    if not args.policy and candidates == [HANDMADE]:
        _say(f"no committed {robot.name} policy in {ZOO}: using the hand-made gait")
    outcome: tuple[GaitFile, str] | str = "no source"
    for number, source in enumerate(candidates):
        if source.endswith(".json"):
            outcome = _certified_gait(robot, Path(source))
        else:
            outcome = _distill(robot, _rollout(robot, source, out), args, duration)
        if not isinstance(outcome, str):
            return outcome[0], source
        _say(f"the gait from {source} cannot run: {outcome}")
        if number + 1 < len(candidates):
            _say(f"trying the next source: {candidates[number + 1]}")
    raise DemoError(f"no certifiable gait: {outcome}")


@dataclass(frozen=True)
class DemoOutcome:
    """How a demo ended: its exit status (0 ran without fault, 1 faulted, 130 interrupted), the
    summary it wrote to ``out/summary.json`` (None when interrupted) and its folder."""

    exit_code: int
    summary: dict[str, Any] | None
    out: Path


def run_demo(args: DemoSettings) -> DemoOutcome:
    """The demo (see the module text), saying what it does as it goes; the summary table is the
    command line's to print (``studio.cli.demo``)."""
    started = time.monotonic()
    robot = load_robot(args.robot)
    duration = float(args.duration)
    if not duration > 0:
        raise ConfigError("--duration must be positive")
    if args.gait is not None and args.policy is not None:
        raise ConfigError("--gait and --policy name two sources; give one")
    out = args.out or Path(f"snakegait-demo-{_dt.datetime.now():%Y%m%d-%H%M%S}")
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} is not empty; pass a new --out")
    out.mkdir(parents=True, exist_ok=True)

    key = generate_key()
    _, public = write_key_pair(key, out / "keys", "demo")
    (out / "keys" / "README.txt").write_text(DEMO_KEY_NOTE)
    trusted = out / "trusted-keys"
    trusted.mkdir()
    shutil.copy(public, trusted / "demo.pub")
    _say(f"demo key {key.key_id_hex} in {out / 'keys'} (DEMO KEY: not for a real robot)")

    gait, source = _gait_to_run(robot, args, duration, out)
    if args.steer and gait.steering is None:
        gait = _with_steering(gait, robot, duration)
        fallback = ZOO / "gaits" / STEERED_FALLBACK.get(robot.name, "")
        default_source = args.gait is None and args.policy is None
        if gait.steering is None and default_source and fallback.is_file():
            _say(f"steering: running the committed steered formula {fallback} instead")
            chosen = _certified_gait(robot, fallback)
            if not isinstance(chosen, str):
                gait, source = chosen[0], str(fallback)
    ran = min(duration, gait.duration) if isinstance(gait.duration, float) else duration
    # The formula open-loop, beside the steered run (an open-loop gait's own replay is that).
    open_loop = replay_gait(gait, robot, duration=ran).metrics() if gait.steering else None
    gait_path = out / "gait.json"
    save_gait(gait, gait_path)
    signature = sign_gait(gait_path, key)
    _say(f"signed {gait_path} -> {signature}")

    bus_run = _run_bus(robot, gait_path, trusted, out, duration)
    if bus_run.interrupted:
        _say(f"interrupted: the executor exited {bus_run.onboard_exit}; logs in {out}")
        return DemoOutcome(130, None, out)
    events = read_events(bus_run.logs)
    summary_event: dict[str, Any] = next(
        (e for e in reversed(events) if e.get("kind") == "summary"), {}
    )
    faults = [e.get("reason", "") for e in events if e.get("kind") == "fault"]
    replay = _replay_metrics(gait, robot, duration)
    bus = bus_metrics(bus_run.telemetry, robot, run_start=0.0)
    frames_sent = sum(1 for message in read_can_log(bus_run.logs) if not message.is_rx)
    ratio = bus["distance"] / replay.distance if replay and replay.distance else float("nan")
    summary = {
        "robot": robot.name,
        "source": source,
        "bus": bus_run.interface,
        "firmware_sim": bus_run.firmware,
        "gait": gait.gait_id,
        "bus_run": bus,
        "replay": replay.model_dump() if replay else None,
        "steered": gait.steering is not None,
        "open_loop_replay": open_loop.model_dump() if open_loop else None,
        "distance_ratio": ratio,
        "frames_sent": frames_sent,
        "clamps": summary_event.get("clamps"),
        "cycles": summary_event.get("cycles"),
        "overruns": summary_event.get("overruns"),
        "final_state": summary_event.get("state"),
        "faults": faults,
        "onboard_exit": bus_run.onboard_exit,
        "wall_s": round(time.monotonic() - started, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return DemoOutcome(0 if bus_run.onboard_exit == 0 and not faults else 1, summary, out)


def _replay_metrics(gait: GaitFile, robot: RobotDescription, duration: float) -> Any:
    """The gait's certified replay metrics over the bus run's span (replayed afresh when the
    certificate covered another span)."""
    replay = gait.certificate.replay if gait.certificate else None
    ran = min(duration, gait.duration) if isinstance(gait.duration, float) else duration
    if replay is not None and abs(replay.duration - (gait.ramp_in + ran + gait.ramp_out)) > 0.02:
        steering = SteeringRun() if gait.steering is not None else None
        replay = replay_gait(gait, robot, duration=ran, steering=steering).metrics()
    return replay


def _with_steering(gait: GaitFile, robot: RobotDescription, duration: float) -> GaitFile:
    """The gait with a calibrated steering block, certified; or the gait as it is, with why."""
    _say("steering: calibrating the formula's turn against its steering input …")
    try:
        steered, calibration, factor = add_steering(gait, robot)
    except StudioError as exc:
        _say(f"steering: {exc}; the formula runs open-loop")
        return gait
    result = certify(steered, robot, replay_duration=periodic_span(steered, duration))
    print(certification_summary(result), flush=True)
    if not result.passed:
        _say(f"steering: not certified ({'; '.join(result.reasons[:2])}); runs open-loop")
        return gait
    block = result.gait.steering
    slope = math.degrees(calibration.slope)
    _say(
        f"steering: {block.shape if block else '?'} family, {slope:+.1f} °/s per unit u"
        + (f", frequencies × {factor:.3f} for headroom" if factor < 1 else "")
        + "; certified over every admissible u(t)"
    )
    return result.gait
