"""onboard's executor against firmware_sim (ideal plant) on a python-can virtual bus.

The bus monitor, attached to its own bus handle, is the referee of what went on the bus.
"""

from __future__ import annotations

import copy
import json
import uuid
from typing import Any

import can
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.faults import FaultInjector, parse_faults
from firmware_sim.monitor import BusMonitor
from firmware_sim.plants import IdealPlant
from onboard.executor import Executor, ExecutorConfig, FaultError, State
from onboard.guards import Envelope
from shared.gaiteval import coefficients, positions
from shared.gaitfile import parse_gait
from shared.mit import MitRanges
from shared.robot import RobotDescription, load_robot

ROBOT = load_robot("eels")
HOST_KINDS = {"command", "enter", "exit", "zero"}  # what the executor itself puts on the bus
RIG_CONFIG = ExecutorConfig()


class Rig:
    """Executor and simulated firmware in lock-step on one virtual bus: the executor's clock is
    the simulator's time and its waits advance the simulator, so every run is deterministic.
    The monitor taps every frame the simulated actuators read or send."""

    def __init__(
        self,
        gait_data: dict[str, Any],
        faults: str = "",
        config: ExecutorConfig = RIG_CONFIG,
        robot: RobotDescription = ROBOT,
    ) -> None:
        channel = f"exec-{uuid.uuid4()}"
        self.buses = [can.Bus(interface="virtual", channel=channel) for _ in range(2)]
        host, firmware_bus = self.buses
        self.gait = parse_gait(json.dumps(gait_data))
        self.monitor = BusMonitor(ROBOT)
        injector = FaultInjector(parse_faults(faults)) if faults else None
        self.sim = FirmwareSim(
            ROBOT, firmware_bus, IdealPlant(ROBOT), faults=injector, taps=[self.monitor]
        )
        self.events: list[str] = []
        self.kinds: list[str] = []  # the kind of each event, in step with ``events``
        self.executor = Executor(
            robot,
            self.gait,
            host,
            config,
            on_event=self._event,
            clock=lambda: self.sim.time,
            wait=self.sim.advance_to,
        )

    def _event(self, kind: str, line: str) -> None:
        self.kinds.append(kind)
        self.events.append(line)

    def close(self) -> None:
        self.sim.advance(0.01)  # let the last frames reach the simulator (and the monitor)
        for bus in self.buses:
            bus.shutdown()


@pytest.fixture
def rig_for(example_gait_dict):  # type: ignore[no-untyped-def]
    rigs: list[Rig] = []

    def make(
        faults: str = "",
        config: ExecutorConfig = RIG_CONFIG,
        robot: RobotDescription = ROBOT,
        **changes: Any,
    ) -> Rig:
        data = dict(example_gait_dict, ramp_in=0.5, ramp_out=0.5, **changes)
        rigs.append(Rig(data, faults, config, robot))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


def test_a_gait_runs_tracks_and_never_leaves_the_envelope(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for()
    rig.executor.arm()
    samples: list[tuple[float, np.ndarray]] = []
    start = rig.sim.time

    def sample() -> bool:
        if rig.executor.state == State.RUNNING:
            samples.append((rig.sim.time - start, np.array(rig.sim.plant.position)))
        return False

    rig.executor.run(duration=2.0, stop=sample)
    assert rig.executor.state == State.IDLE
    states = [e.split("-> ")[1].split(" ")[0] for e in rig.events if "-> " in e]
    assert states == ["ARMED", "RAMP_IN", "RUNNING", "RAMP_OUT", "IDLE"]
    rig.sim.advance(0.01)
    envelope = Envelope.for_robot(ROBOT)
    commands = [r for r in rig.monitor.records if r.kind == "command"]
    assert len(commands) >= 20 * 250  # ≥ 2.5 s of 100 Hz cycles for 20 joints
    index = {j.name: i for i, j in enumerate(ROBOT.joints)}
    outside = [
        r
        for r in commands
        if not envelope.lower[index[r.joint]] - 4e-4
        <= r.fields["p"]
        <= envelope.upper[index[r.joint]] + 4e-4
    ]
    assert outside == []
    assert rig.monitor.violations == []
    sent = [r for r in rig.monitor.records if r.kind != "reply"]
    assert [r.kind for r in sent[:40]] == ["command"] * 20 + ["enter"] * 20
    assert all(r.fields["kp"] == 0.0 and r.fields["kd"] == 0.0 for r in sent[:20])
    assert [r.kind for r in sent].count("exit") == 20  # FD to every node at the end
    # The law certification proves a gait under: PD to the set-point with damping, no
    # velocity feed-forward (v_des 0 in every command), the description's gains.
    commands = [r for r in sent if r.kind == "command" and r.fields["kp"] > 0.0]
    assert commands
    v_low, v_high = MitRanges.for_robot(ROBOT).v
    v_step = float(np.max(v_high - v_low)) / 4095  # the 12-bit field's step: 0 is between two
    assert all(abs(r.fields["v"]) <= v_step for r in commands)
    gains = np.array([(r.fields["kp"], r.fields["kd"]) for r in commands])
    control = ROBOT.control
    assert np.allclose(gains, (control.kp, control.kd), rtol=1e-3)  # 12-bit fields
    # Tracking while RUNNING: the plant follows the gait within 0.15 rad (PD on a 0.6 kg·m²
    # joint at 100 Hz, the damping lagging the motion: measured 0.104 rad; with the rate as a
    # feed-forward it was 0.05, a law the studio's replay does not model).
    c = coefficients(rig.gait)
    errors = [np.max(np.abs(q - positions(c, t))) for t, q in samples[20:]]
    assert max(errors) < 0.15, max(errors)


def test_period_errors_are_the_schedule_in_lock_step(rig_for) -> None:  # type: ignore[no-untyped-def]
    # Lock-step waits land exactly on each deadline, so the recorded cycle starts are the
    # schedule itself: every period error is rounding, and the ring keeps the newest cycles.
    config = ExecutorConfig(start_history=64)
    rig = rig_for(config=config)
    rig.executor.arm()
    rig.executor.run(duration=1.0)
    errors = rig.executor.period_errors()
    assert errors.shape == (63,)
    assert np.abs(errors).max() < 1e-9
    assert rig.executor.period_errors(10).shape == (9,)
    assert rig.executor.stats.cycles > 64


def test_dead_node_is_a_fault_with_a_safe_stop(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for(faults='[[fault]]\nkind = "dead"\nnodes = [4]\nafter = 1.0\n')
    rig.executor.arm()
    with pytest.raises(FaultError, match="stale feedback from bend_01"):
        rig.executor.run(duration=3.0)
    assert rig.executor.state == State.FAULT
    rig.sim.advance(0.01)
    sent = [r.kind for r in rig.monitor.records if r.kind != "reply"]
    assert sent[-20:] == ["exit"] * 20  # the last thing sent: FD to every node
    assert sent[-40:-20] == ["command"] * 20  # right after damping commands
    damping = [r for r in rig.monitor.records if r.kind == "command"][-20:]
    assert all(r.fields["kp"] == 0.0 and r.fields["kd"] > 0 for r in damping)


def _ended_safely(rig: Rig) -> None:
    """From the monitor's record: damping commands, then FD to every node, nothing after."""
    rig.sim.advance(0.01)
    sent = [r for r in rig.monitor.records if r.kind in HOST_KINDS]
    assert [r.kind for r in sent[-20:]] == ["exit"] * 20
    assert all(r.fields["kp"] == 0.0 and r.fields["kd"] > 0 for r in sent[-40:-20])


def _arm_and_run(rig: Rig) -> None:
    rig.executor.arm()
    rig.executor.run()


@pytest.mark.parametrize(
    ("name", "faults", "outcome"),
    [
        (
            "1% reply loss",
            'seed = 1\n[[fault]]\nkind = "drop_replies"\nnodes = [5]\nfraction = 0.01\n',
            "IDLE",
        ),
        (
            "10% reply loss",
            'seed = 1\n[[fault]]\nkind = "drop_replies"\nnodes = [5]\nfraction = 0.10\n',
            "IDLE",
        ),
        (
            "late replies",
            '[[fault]]\nkind = "delay_replies"\ndistribution = "fixed"\nvalue = 0.02\n',
            "IDLE",
        ),
        (
            "stuck joint",
            '[[fault]]\nkind = "stuck"\nnodes = [6]\nmode = "locked"\nafter = 1.0\n',
            "tracking error",
        ),
        (
            "wrong-ID replies",
            '[[fault]]\nkind = "wrong_id"\nnodes = [8]\nfraction = 1.0\nreply_id = 99\n',
            "arming: no reply from bend_03",
        ),
        ("bus-off", '[[fault]]\nkind = "bus_off"\nstart = 1.0\nduration = 0.3\n', "stale feedback"),
    ],
)
def test_fault_matrix(rig_for, name: str, faults: str, outcome: str) -> None:  # type: ignore[no-untyped-def]
    # A joint of this gait swings ±0.45 rad, so a locked one shows against a 0.2 rad limit
    # (the tracking fault's limit is the robot description's [safety] table).
    limit = 0.2 if name == "stuck joint" else ROBOT.safety.tracking_error_limit
    safety = ROBOT.safety.model_copy(update={"tracking_error_limit": limit})
    rig = rig_for(
        faults=faults,
        duration=2.5,
        config=ExecutorConfig(overrun_streak=1000),
        robot=ROBOT.model_copy(update={"safety": safety}),
    )
    if outcome == "IDLE":
        rig.executor.arm()
        rig.executor.run()
        assert rig.executor.state == State.IDLE, name
        rig.sim.advance(0.01)
        sent = [r.kind for r in rig.monitor.records if r.kind in HOST_KINDS]
        assert sent[-20:] == ["exit"] * 20
        return
    with pytest.raises(FaultError, match=outcome):
        _arm_and_run(rig)
    if rig.executor.state != State.FAULT:  # refused while arming: the caller's safe stop
        rig.executor.fault("arming failed")
    _ended_safely(rig)


def test_one_node_losing_every_reply_mid_run_faults_within_the_stale_limit(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for(faults='[[fault]]\nkind = "dead"\nnodes = [9]\nafter = 1.2\n')
    rig.executor.arm()
    with pytest.raises(FaultError, match="stale feedback from twist_04"):
        rig.executor.run(duration=3.0)
    fault_line = next(e for e in rig.events if "-> FAULT" in e)
    assert float(fault_line.split()[0]) > 0  # logged with its time
    _ended_safely(rig)


def test_stop_request_ramps_out(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for()
    rig.executor.arm()
    start = rig.sim.time
    rig.executor.run(duration=30.0, stop=lambda: rig.sim.time - start > 1.0)
    assert rig.executor.state == State.IDLE
    assert any("-> RAMP_OUT (stop requested)" in e for e in rig.events)
    assert rig.sim.time - start < 2.5  # ramp-in 0.5 s, 1 s, then the 0.5 s ramp-out


def test_a_stall_of_the_executor_is_an_overrun_not_stale_feedback(rig_for) -> None:  # type: ignore[no-untyped-def]
    # The whole process stops for 150 ms between two cycles (as this project's VMs do now and
    # then): the simulator's time runs on, but no command was sent in between, so no node
    # owes a reply for it.  The run goes on; the stall shows as one overrun, with its lateness.
    rig = rig_for()
    stalled: list[float] = []

    def wait(deadline: float) -> None:
        if rig.executor.state == State.RUNNING and not stalled:
            stalled.append(rig.sim.time)
            deadline += 0.15
        rig.sim.advance_to(deadline)

    rig.executor.wait = wait
    rig.executor.arm()
    rig.executor.run(duration=1.5)
    assert rig.executor.state == State.IDLE
    assert stalled
    assert rig.executor.stats.overruns == 1
    assert rig.executor.stats.worst_lateness == pytest.approx(0.15, abs=0.011)
    overruns = [e for e in rig.events if "overrun:" in e]
    assert len(overruns) == 1 and "ms late" in overruns[0]
    assert not any("stale" in e for e in rig.events)


class _RefusingBus(can.BusABC):
    """A bus whose send fails ``refusals`` times from the ``after``-th frame on (ENOBUFS)."""

    def __init__(self, inner: can.BusABC, after: int, refusals: int) -> None:
        self.inner, self.after, self.refusals, self.sent = inner, after, refusals, 0
        super().__init__(channel=None)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent += 1
        if self.sent > self.after and self.refusals > 0:
            self.refusals -= 1
            raise can.CanOperationError("Failed to transmit: No buffer space available", 105)
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), False

    def shutdown(self) -> None:  # the rig shuts the inner bus down
        super().shutdown()


def test_a_bus_error_on_send_takes_the_safe_stop_and_says_why(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for()
    rig.executor.bus = refusing = _RefusingBus(rig.executor.bus, after=20 * 120, refusals=1)
    rig.executor.arm()
    with pytest.raises(FaultError, match="CanOperationError: Failed to transmit"):
        rig.executor.run(duration=3.0)
    refusing.shutdown()
    assert rig.executor.state == State.FAULT
    assert "No buffer space" in (rig.executor.fault_reason or "")
    _ended_safely(rig)  # damping and FD went out all the same


def test_a_bus_that_refuses_the_safe_stop_too_still_ends_in_fault(rig_for) -> None:  # type: ignore[no-untyped-def]
    rig = rig_for()
    rig.executor.bus = refusing = _RefusingBus(rig.executor.bus, after=20 * 120, refusals=10_000)
    rig.executor.arm()
    with pytest.raises(FaultError, match="CanOperationError"):
        rig.executor.run(duration=3.0)
    refusing.shutdown()
    assert rig.executor.state == State.FAULT
    assert any("safe stop: 40 frames not sent" in e for e in rig.events)


def test_clamps_reach_the_sink_as_guard_events_and_transitions_as_lifecycle(  # type: ignore[no-untyped-def]
    rig_for, example_gait_dict
) -> None:
    # An (uncertified) gait whose bend_00 sits beyond its stop: the envelope guard clamps it
    # every cycle, and says so as a ``guard`` event (a clamp line contains "->", so a
    # classifier of strings had filed it as a lifecycle event).
    form = copy.deepcopy(example_gait_dict["form"])
    form["joints"][1]["offset"] = 3.0
    rig = rig_for(form=form)
    rig.executor.arm()
    rig.executor.run(duration=0.3)
    guard = [e for e, k in zip(rig.events, rig.kinds, strict=True) if k == "guard"]
    assert guard and all("envelope" in e and "bend_00" in e and "->" in e for e in guard)
    lifecycle = [e for e, k in zip(rig.events, rig.kinds, strict=True) if k == "lifecycle"]
    assert [e.split("-> ")[1].split(" ")[0] for e in lifecycle] == [
        "ARMED",
        "RAMP_IN",
        "RUNNING",
        "RAMP_OUT",
        "IDLE",
    ]
    assert set(rig.kinds) <= {"lifecycle", "guard", "overrun"}


def test_late_cycles_that_drain_right_after_sending_are_not_counted_as_silence(rig_for) -> None:  # type: ignore[no-untyped-def]
    # Eight cycles in a row are preempted *before* their send (their compute "takes" 15 ms):
    # each ends late, the schedule restarts at once, and the next cycle drains right after the
    # last send, before any node could answer (in lock-step, not at all: the simulator only
    # runs in waits).  Counted as silence, eight such cycles made a stale-feedback FAULT of
    # nodes that answered everything they had time to; they are overruns, and the run goes on.
    rig = rig_for(config=ExecutorConfig(overrun_streak=100))
    skew = [0.0]
    late = {"left": 0}
    rig.executor.clock = lambda: rig.sim.time + skew[0]
    rig.executor.wait = lambda deadline: rig.sim.advance_to(deadline - skew[0])
    compute = rig.executor.compute

    def slow_compute(t_ramp: float, t_gait: float, phase: State):  # type: ignore[no-untyped-def]
        if phase == State.RUNNING and late["left"] == 0 and not hasattr(slow_compute, "done"):
            late["left"], slow_compute.done = 8, True  # type: ignore[attr-defined]
        if late["left"]:
            late["left"] -= 1
            skew[0] += 0.015
        return compute(t_ramp, t_gait, phase)

    rig.executor.compute = slow_compute  # type: ignore[method-assign]
    rig.executor.arm()
    rig.executor.run(duration=1.0)
    assert rig.executor.state == State.IDLE
    assert rig.executor.stats.overruns >= 8
    assert not any("stale" in e for e in rig.events)
