"""Random certified gaits × random fault schedules, lock-step, the bus monitor as referee.

    .venv/bin/python benchmarks/fault_properties.py [--scenarios 1000] [--seed 0]

Each seeded scenario draws a gait (1-3 sines per joint inside the envelope and 90 % of the rate
limit, certified by its analytic bounds, 0.3-0.6 s ramps, 0.5-1.5 s of RUNNING) and a fault
(none, a dead node, a locked joint, a frozen encoder, a bus-off, dropped, late, corrupted or
misaddressed replies, at a random time and node), and runs the onboard executor against
firmware_sim (ideal plant) in lock-step: the executor's clock is the simulator's, so every run is
exact and repeatable.  The bus monitor, tapping every frame firmware_sim reads, is the referee:

- no command outside the certified envelope (the robot's limits less margins) and none that the
  monitor flags against the robot's limits;
- no change of a joint's set-point between two commands beyond its rate limit × the period;
- a dead node or a bus-off long enough to be detected: FAULT within 3 cycles of the cycle in
  which the stale-feedback rule (``stale_cycles`` silent cycles) is first met;
- the run ends with the safe stop completed (damping commands, then FD to every node, nothing
  after), or every node ends in damping or rest by its own watchdog.

Prints the outcomes per fault kind; exit 1 on any violation.  ``tests/integration/
test_fault_properties.py`` runs a few dozen of these scenarios in CI.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
import uuid
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from firmware_sim.bus import FirmwareSim
from firmware_sim.faults import FaultInjector, parse_faults
from firmware_sim.monitor import BusMonitor
from firmware_sim.plants import IdealPlant
from onboard.executor import Executor, ExecutorConfig, FaultError, State
from onboard.guards import Envelope
from shared.gaiteval import coefficients, gait_bounds
from shared.gaitfile import parse_gait
from shared.robot import RobotDescription, description_hash, load_robot

KINDS = (
    "none",
    "dead",
    "locked",
    "encoder",
    "bus_off",
    "drop_replies",
    "delay_replies",
    "corrupt",
    "wrong_id",
)
LATENCY_CYCLES = 3


def with_bound_certificate(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (a gait as JSON data) with a certificate of its own analytic bounds: what the
    onboard verifier accepts from a gait inside the robot's limits (no replay was run: its
    figures are placeholders)."""
    names = [j["joint"] for j in data["form"]["joints"]]
    b = gait_bounds(coefficients(parse_gait(json.dumps(data))))
    bounds = zip(names, b.max_abs_position, b.max_abs_velocity, b.max_abs_acceleration, strict=True)
    replay = ("distance", "speed", "lateral_divergence", "peak_torque", "max_tracking_error")
    run = data["duration"] if isinstance(data["duration"], (int, float)) else 86400.0
    span = float(data["ramp_in"]) + float(run) + float(data["ramp_out"])
    certificate = {
        "certified_at": "2026-12-15T00:00:00Z",
        "code_version": "bench",
        "bounds": [
            {
                "joint": joint,
                "max_abs_position": float(p),
                "max_abs_velocity": float(v),
                "max_abs_acceleration": float(a),
            }
            for joint, p, v, a in bounds
        ],
        "checks": [
            {"name": "p", "passed": True, "value": 0.0, "limit": 1.0, "margin": 1.0, "unit": "-"}
        ],
        # A certificate covers the whole run it permits (the executor runs a gait no longer
        # than its replay's span): the placeholder covers the file's duration, or a day of a
        # periodic gait (the soak runs one for an hour).
        "replay": {"duration": span, **dict.fromkeys(replay, 0.0), "guard_clamps": 0},
    }
    return {**data, "certificate": certificate}


def random_gait(robot: RobotDescription, rng: np.random.Generator) -> dict[str, Any]:
    """A gait inside the envelope and 90 % of the rate limit, certified by its bounds."""
    lower, upper = Envelope.for_robot(robot).lower, Envelope.for_robot(robot).upper
    rates = robot.velocity_limits()
    k = int(rng.integers(1, 4))
    joints = []
    for n, joint in enumerate(robot.joints):
        base = float(rng.uniform(0.2, 1.2))
        frequency = base * np.arange(1, k + 1)
        weights = rng.dirichlet(np.ones(k))
        budget = 0.9 * rates[n] / (2 * math.pi)  # Σ A·f ≤ this keeps Σ A·2πf ≤ 0.9 v_max
        reach = 0.8 * min(-lower[n], upper[n], 2.5)
        amplitude = weights * min(reach, budget / float(weights @ frequency))
        offset = float(rng.uniform(-1, 1) * 0.2 * (reach - amplitude.sum()))
        joints.append(
            {
                "joint": joint.name,
                "offset": offset,
                "components": [
                    {
                        "amplitude": float(a),
                        "frequency_hz": float(f),
                        "phase": float(rng.uniform(0, 2 * math.pi)),
                    }
                    for a, f in zip(amplitude, frequency, strict=True)
                ],
            }
        )
    data: dict[str, Any] = {
        "schema_version": 1,
        "gait_id": "property",
        "robot": {"name": robot.name, "description_hash": description_hash(robot)},
        "form": {"kind": "fourier", "joints": joints},
        "duration": float(rng.uniform(0.5, 1.5)),
        "ramp_in": float(rng.uniform(0.3, 0.6)),
        "ramp_out": float(rng.uniform(0.3, 0.6)),
        "provenance": {"created_at": "2026-12-15T00:00:00Z", "code_version": "property"},
    }
    return with_bound_certificate(data)


def random_fault(robot: RobotDescription, rng: np.random.Generator, kind: str) -> str:
    """A faults-file text for ``kind`` at a random node and time (start between arming and the
    gait's end); "" for none."""
    node = int(rng.choice(robot.can_ids()))
    start = float(rng.uniform(0.2, 1.8))
    head = f'seed = {int(rng.integers(0, 2**31))}\n[[fault]]\nkind = "{kind}"\nnodes = [{node}]\n'
    body = {
        "none": lambda: None,
        "dead": lambda: f"after = {start}\n",
        "locked": lambda: f'after = {start}\nmode = "locked"\n',
        "encoder": lambda: f'after = {start}\nmode = "encoder"\n',
        "drop_replies": lambda: f"fraction = {float(rng.uniform(0.0, 0.3))}\n",
        "delay_replies": lambda: f'distribution = "fixed"\nvalue = {float(rng.uniform(0, 0.04))}\n',
        "corrupt": lambda: (
            f"fraction = {float(rng.uniform(0, 0.2))}\nbyte = {rng.integers(0, 6)}\n"
        ),
        "wrong_id": lambda: f"fraction = {float(rng.uniform(0.0, 1.0))}\nreply_id = 99\n",
    }
    if kind == "bus_off":  # the whole bus: no nodes
        duration = float(rng.uniform(0.005, 0.3))
        return f'[[fault]]\nkind = "bus_off"\nstart = {start}\nduration = {duration}\n'
    text = body[kind]()
    if text is None:
        return ""
    return (
        head.replace('kind = "locked"', 'kind = "stuck"').replace(
            'kind = "encoder"', 'kind = "stuck"'
        )
        + text
    )


@dataclass
class Outcome:
    kind: str
    end: str  # "IDLE" or the fault reason's first words
    violations: list[str] = field(default_factory=list)


def scenario(seed: int, robot: RobotDescription | None = None) -> Outcome:
    """One seeded scenario (see the module docstring); the violations found, if any."""
    robot = robot or load_robot("eels")
    rng = np.random.default_rng(seed)
    kind = KINDS[seed % len(KINDS)]
    gait = parse_gait(json.dumps(random_gait(robot, rng)))
    faults_text = random_fault(robot, rng, kind)
    channel = f"prop-{uuid.uuid4()}"
    host, firmware_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    monitor = BusMonitor(robot)
    injector = FaultInjector(parse_faults(faults_text)) if faults_text else None
    sim = FirmwareSim(robot, firmware_bus, IdealPlant(robot), faults=injector, taps=[monitor])
    config = ExecutorConfig(overrun_streak=10**6)
    fault_time: list[float] = []
    executor = Executor(
        robot,
        gait,
        host,
        config,
        clock=lambda: sim.time,
        wait=sim.advance_to,
        on_event=lambda k, line: fault_time.append(sim.time) if "-> FAULT" in line else None,
    )
    outcome = Outcome(kind, "IDLE")
    try:
        try:
            executor.arm()
            executor.run()
        except FaultError as exc:
            outcome.end = _reason(str(exc))
            if executor.state != State.FAULT:
                executor.fault(str(exc))
        end_time = sim.time
        sim.advance(0.3)  # the last frames reach the simulator, and any watchdog trips
        expected = _detectable_at(faults_text, config, executor.dt)
        if expected is not None and expected + executor.dt >= end_time:
            expected = None  # the run was over before the fault could be seen
        _referee(robot, monitor, sim, executor, expected, fault_time, outcome)
    finally:
        host.shutdown()
        firmware_bus.shutdown()
    return outcome


def _reason(text: str) -> str:
    """A fault reason without its joint names and numbers, to count alike ones together."""
    text = re.sub(r"(twist|bend)_\d+(, (twist|bend)_\d+)*", "J", text.split(":", maxsplit=1)[0])
    return re.sub(r"[-+]?\d+\.\d+", "x", text)[:42]


def _referee(
    robot: RobotDescription,
    monitor: BusMonitor,
    sim: FirmwareSim,
    executor: Executor,
    expected: float | None,
    fault_time: list[float],
    outcome: Outcome,
) -> None:
    v = outcome.violations
    v += [f"monitor: {m}" for m in monitor.violations]
    envelope = Envelope.for_robot(robot)
    index = {j.name: i for i, j in enumerate(robot.joints)}
    rates = robot.velocity_limits()
    commands = [r for r in monitor.records if r.kind == "command"]
    last: dict[str, float] = {}
    for r in commands:
        j = index[r.joint]
        p, gains = r.fields["p"], r.fields["kp"]
        if not envelope.lower[j] - 4e-4 <= p <= envelope.upper[j] + 4e-4:
            v.append(f"{r.joint} commanded {p:+.4f} rad, outside the envelope")
        if gains > 0 and r.joint in last and abs(p - last[r.joint]) > rates[j] * executor.dt + 1e-3:
            v.append(f"{r.joint} set-point moved {abs(p - last[r.joint]):.4f} rad in one cycle")
        if gains > 0:
            last[r.joint] = p
    sent = [r.kind for r in monitor.records if r.kind in ("command", "enter", "exit", "zero")]
    safe_stop = sent[-robot.n_joints :] == ["exit"] * robot.n_joints
    modes = {node.mode.value for node in sim.nodes}
    if not safe_stop and not modes <= {"damping", "rest"}:
        v.append(f"no safe stop and nodes left in {sorted(modes)}")
    if expected is not None:
        if not fault_time:
            v.append(f"a fault detectable at {expected:.3f} s never faulted")
        elif fault_time[0] > expected + LATENCY_CYCLES * executor.dt + 1e-9:
            v.append(f"FAULT at {fault_time[0]:.3f} s, detectable at {expected:.3f} s")


def _detectable_at(faults_text: str, config: ExecutorConfig, dt: float) -> float | None:
    """When the stale-feedback rule is first met for a dead node or a bus-off long enough to be
    certainly seen (None: no such fault)."""
    if not faults_text:
        return None
    spec = parse_faults(faults_text).fault[0]
    silent = config.stale_cycles * dt
    if spec.kind == "dead":
        start, length = spec.after, math.inf
    elif spec.kind == "bus_off":
        start, length = spec.start, spec.duration
    else:
        return None
    if length < silent + 2 * dt:  # too short to be certain it is seen
        return None
    return start + silent + dt


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = load_robot("eels")
    counts: Counter[tuple[str, str]] = Counter()
    bad: list[tuple[int, Outcome]] = []
    started = time.monotonic()
    for number in range(args.scenarios):
        seed = args.seed + number
        outcome = scenario(seed, robot)
        counts[(outcome.kind, outcome.end)] += 1
        if outcome.violations:
            bad.append((seed, outcome))
    print(f"{'fault':<14} {'ends':<42} {'runs':>5}")
    for (kind, end), n in sorted(counts.items()):
        print(f"{kind:<14} {end:<42} {n:>5}")
    wall = time.monotonic() - started
    print(f"{args.scenarios} scenarios in {wall:.0f} s; violations in {len(bad)}")
    for seed, outcome in bad[:20]:
        print(f"  seed {seed} ({outcome.kind}): {outcome.violations[:3]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
