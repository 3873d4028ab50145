"""Executor units that need no simulator: a fake clock and a bus that answers every frame."""

from __future__ import annotations

import copy
import json
from typing import Any

import can
import numpy as np
import pytest

from onboard.executor import Executor, ExecutorConfig, ExecutorConfigError, FaultError, State
from onboard.guards import Envelope
from shared.gaiteval import coefficients, positions
from shared.gaitfile import parse_gait
from shared.mit import MitRanges, carried, decode_commands, encode_replies
from shared.robot import load_robot

ROBOT = load_robot("eels")


class EchoBus(can.BusABC):  # type: ignore[misc]
    """Answers every frame with the reply an actuator at zero would send; records what it got."""

    def __init__(self) -> None:
        super().__init__(channel="echo")
        self.sent: list[can.Message] = []
        self.inbox: list[can.Message] = []
        self.ranges = MitRanges.for_robot(ROBOT)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(copy.deepcopy(msg))  # the executor reuses its preallocated messages
        data = encode_replies(msg.arbitration_id, 0.0, 0.0, 0.0, self.ranges)[0].tobytes()
        self.inbox.append(can.Message(arbitration_id=0, data=data, is_extended_id=False))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self.inbox.pop(0) if self.inbox else None), False


class SlowClock:
    """Each reading is `step` seconds after the previous: every cycle overruns."""

    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def _gait(example: dict[str, Any]) -> Any:
    return parse_gait(json.dumps(dict(example, ramp_in=0.1, ramp_out=0.1)))


def test_overrun_streak_faults_and_stops_safely(example_gait_dict: dict[str, Any]) -> None:
    bus = EchoBus()
    executor = Executor(
        ROBOT,
        _gait(example_gait_dict),
        bus,
        ExecutorConfig(overrun_streak=5),
        clock=SlowClock(0.02),
    )
    executor.arm()
    assert executor.state == State.ARMED
    with pytest.raises(FaultError, match="5 cycles in a row overran"):
        executor.run(duration=10.0)
    assert executor.state == State.FAULT
    assert executor.stats.overruns == 5
    assert [bytes(m.data)[-1] for m in bus.sent[-20:]] == [0xFD] * 20
    # before FD, the damping frames: kp 0, the watchdog's kd, and t_ff cancelling what the
    # zero velocity field adds through that kd (shared.mit.still_torque)
    ranges = MitRanges.for_robot(ROBOT)
    damping = decode_commands(np.array([list(m.data) for m in bus.sent[-40:-20]], np.uint8), ranges)
    assert np.all(damping.kp == 0.0) and np.all(damping.kd > 0.0)
    assert np.abs(damping.kd * damping.v + damping.t).max() <= ranges.lsb("t").max() / 2


def test_nothing_but_zero_gains_and_enable_before_armed(example_gait_dict: dict[str, Any]) -> None:
    bus = EchoBus()
    executor = Executor(ROBOT, _gait(example_gait_dict), bus)
    executor.arm()
    first = bus.sent[:40]
    assert all(bytes(m.data) != b"\xff" * 7 + b"\xfc" for m in first[:20])
    ranges = MitRanges.for_robot(ROBOT)
    gains = decode_commands(np.array([list(m.data) for m in first[:20]], dtype=np.uint8), ranges)
    assert np.all(gains.kp == 0.0) and np.all(gains.kd == 0.0)
    assert all(bytes(m.data) == b"\xff" * 7 + b"\xfc" for m in first[20:40])
    with pytest.raises(RuntimeError, match="not IDLE"):
        executor.arm()


def test_run_needs_arming(example_gait_dict: dict[str, Any]) -> None:
    executor = Executor(ROBOT, _gait(example_gait_dict), EchoBus())
    with pytest.raises(RuntimeError, match="not ARMED"):
        executor.run(duration=1.0)


def test_ramp_in_is_c1_from_the_measured_pose(example_gait_dict: dict[str, Any]) -> None:
    executor = Executor(ROBOT, _gait(example_gait_dict), EchoBus())
    executor._ramp_start = np.full(ROBOT.n_joints, 0.2)
    begin, begin_rate = executor._target(0.0, 0.0, State.RAMP_IN)
    np.testing.assert_allclose(begin, 0.2)
    np.testing.assert_allclose(begin_rate, 0.0, atol=1e-12)
    end, end_rate = executor._target(0.1, 0.1, State.RAMP_IN)
    running, running_rate = executor._target(0.0, 0.1, State.RUNNING)
    np.testing.assert_allclose(end, running)
    np.testing.assert_allclose(end_rate, running_rate)


class JitteryClock:
    """A clock whose waits overshoot each deadline by a random 0-3 ms (a busy machine)."""

    def __init__(self, seed: int) -> None:
        self.now = 0.0
        self.rng = np.random.default_rng(seed)

    def __call__(self) -> float:
        return self.now

    def wait(self, deadline: float) -> None:
        self.now = max(self.now, deadline) + float(self.rng.uniform(0.0, 0.003))


def test_commands_sample_the_gait_at_the_scheduled_instants(
    example_gait_dict: dict[str, Any],
) -> None:
    # Wake-up jitter must not enter the commanded trajectory: cycle k commands φ(k·dt).
    bus, clock = EchoBus(), JitteryClock(0)
    gait = _gait(example_gait_dict)
    executor = Executor(ROBOT, gait, bus, clock=clock, wait=clock.wait)
    executor.arm()
    executor.run(duration=1.0)
    assert executor.stats.overruns == 0
    commands = [m for m in bus.sent if bytes(m.data)[:7] != b"\xff" * 7]
    frames = np.array([list(m.data) for m in commands[20:]], dtype=np.uint8)  # after arming
    cycles = frames.reshape(-1, 20, 8)
    ranges = MitRanges.for_robot(ROBOT)
    c = coefficients(gait)
    envelope = Envelope.for_robot(ROBOT)  # the example gait reaches past a few joints' margins
    # From 0.4 s: the 0.1 s ramp-in is rate-limited and catches up on the gait for a while.
    running = range(int(0.4 / executor.dt), int(1.1 / executor.dt) - 2)
    for k in running:
        sent = decode_commands(cycles[k], ranges).p
        want = np.clip(positions(c, k * executor.dt), envelope.lower, envelope.upper)
        np.testing.assert_allclose(sent, want, atol=ranges.lsb("p").max())
    assert executor.gait_clock.resyncs == 1  # exact once, then the phasors turned every cycle


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"rate_hz": 0.0}, "rate"),
        ({"rate_hz": float("nan")}, "rate"),
        ({"spin": -1e-3}, "spin"),
        ({"spin_share": 1.5}, "spin_share"),
        ({"start_history": 1}, "start_history"),
    ],
)
def test_bad_settings_are_refused(change: dict[str, float], message: str) -> None:
    with pytest.raises(ExecutorConfigError, match=message):
        ExecutorConfig(**change)  # type: ignore[arg-type]


@pytest.mark.parametrize("law", ["position", "rate_feedforward"])
def test_each_frame_carries_the_velocity_set_point_of_the_gaits_law(
    example_gait_dict: dict[str, Any], law: str
) -> None:
    # v_des is 0 on the position law and the guarded set-point's own rate over the last cycle
    # on the rate feed-forward (shared.command_law), as the frame carries it.
    bus, clock = EchoBus(), JitteryClock(0)
    example = dict(example_gait_dict, schema_version=2, command_law=law)
    executor = Executor(ROBOT, _gait(example), bus, clock=clock, wait=clock.wait)
    executor.arm()
    executor.run(duration=1.0)
    commands = [m for m in bus.sent if bytes(m.data)[:7] != b"\xff" * 7]
    frames = np.array([list(m.data) for m in commands[20:]], dtype=np.uint8)
    ranges = MitRanges.for_robot(ROBOT)
    sent = [decode_commands(cycle, ranges) for cycle in frames.reshape(-1, 20, 8)]
    p = np.array([c.p for c in sent])
    v = np.array([c.v for c in sent])
    if law == "position":  # 0 as the 12-bit field carries it: half an LSB, +0.0159 rad/s
        np.testing.assert_array_equal(
            v, np.broadcast_to(carried(ranges, "v", np.zeros(20)), v.shape)
        )
        # and t_ff cancels what that zero adds through kd (shared.mit.still_torque): the
        # firmware's kd·v_des + t_ff is within half a t_ff step of 0, not 0.84 N·m.
        push = np.array([c.kd * c.v + c.t for c in sent])
        assert np.abs(push).max() <= ranges.lsb("t").max() / 2
        return
    # p is quantised to its field on the way, so its difference is good to two of its LSBs.
    rate = np.diff(p, axis=0) / executor.dt
    tolerance = ranges.lsb("v").max() + 2 * ranges.lsb("p").max() / executor.dt
    # (the last cycle's frames are the stop's, which hold the pose)
    np.testing.assert_allclose(v[1:-1], rate[:-1], atol=tolerance)
    assert np.abs(v).max() > 1.0  # the gait moves: the feed-forward is not zero
