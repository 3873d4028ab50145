"""The simulated firmware's state machine, frame by frame."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.node import ZERO_SILENCE_S, ActuatorNode, Mode
from shared.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    MitRanges,
    decode_replies,
    encode_commands,
)
from shared.robot import load_robot

ROBOT = load_robot("eels")
MODEL = ROBOT.actuator_of(0)
RANGES = MitRanges.from_model(MODEL)


def node() -> ActuatorNode:
    return ActuatorNode(can_id=3, model=MODEL, torque_limit=150.0)


def command(p: float, v: float, kp: float, kd: float, t: float) -> bytes:
    return encode_commands(p, v, kp, kd, t, RANGES)[0].tobytes()


def reply_of(data: bytes | None) -> tuple[int, float, float, float]:
    assert data is not None
    r = decode_replies(data, RANGES)
    return int(r.actuator_id[0]), float(r.p[0]), float(r.v[0]), float(r.i[0])


def test_rest_ignores_commands_but_answers_every_frame() -> None:
    n = node()
    reply = n.handle(command(1.0, 0, 100, 1, 0), 0.0, 0.25, -0.5)
    actuator, p, v, _ = reply_of(reply)
    assert (actuator, n.mode) == (3, Mode.REST)
    assert p == pytest.approx(0.25, abs=float(RANGES.lsb("p")))
    assert v == pytest.approx(-0.5, abs=float(RANGES.lsb("v")))
    assert n.counters.ignored_in_rest == 1
    assert n.compute_torque(0.001, 0.25, 0.0) == 0.0


def test_mode_transitions_enter_exit() -> None:
    n = node()
    assert n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0) is not None
    assert n.mode == Mode.MOTOR
    n.handle(EXIT_MOTOR_MODE, 0.01, 0.0, 0.0)
    assert n.mode == Mode.REST
    assert n.compute_torque(0.02, 0.0, 0.0) == 0.0
    assert [e.split(" ", 1)[1] for e in n.events] == [
        "rest -> motor: enter motor mode",
        "motor -> rest: exit motor mode",
    ]


def test_pd_law_against_a_hand_computed_torque() -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(command(0.5, 1.0, 200.0, 10.0, 5.0), 0.001, 0.0, 0.0)
    # decoded fields, quantised: use what the node decoded
    want = n.kp * (n.p_des - 0.1) + n.kd * (n.v_des - 0.2) + n.t_ff
    assert n.compute_torque(0.002, 0.1, 0.2) == pytest.approx(want)
    assert want == pytest.approx(200 * 0.4 + 10 * 0.8 + 5, rel=2e-3)
    n.handle(command(12.0, 0, 2000.0, 0, 0), 0.003, 0.0, 0.0)
    assert n.compute_torque(0.004, 0.0, 0.0) == 150.0  # saturated to the torque limit


def test_the_law_handed_to_the_plant_is_the_pd_law_with_the_zero_offset_folded_in() -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(SET_ZERO, 0.001, 0.3, 0.0)  # the joint reads 0 at 0.3 rad
    n.handle(command(0.5, 1.0, 200.0, 10.0, 5.0), 0.002, 0.3, 0.0)
    constant, stiffness, damping = n.law(0.003, 0.45, -0.2)  # true joint state
    assert (stiffness, damping) == (n.kp, n.kd)
    want = n.kp * (n.p_des - (0.45 - 0.3)) + n.kd * (n.v_des + 0.2) + n.t_ff
    assert constant - stiffness * 0.45 - damping * -0.2 == pytest.approx(want, rel=1e-12)
    assert n.torque == pytest.approx(want, rel=1e-12)  # what the replies report
    n.handle(EXIT_MOTOR_MODE, 0.004, 0.0, 0.0)
    assert n.law(0.005, 0.45, -0.2) == (0.0, 0.0, 0.0)


def test_the_watchdogs_damping_is_a_law_of_the_rate_alone() -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(command(0.5, 0.0, 200.0, 10.0, 0.0), 0.001, 0.0, 0.0)
    later = 0.001 + MODEL.timeout_ms / 1000.0 + 0.01
    assert n.law(later, 0.2, 1.5) == (0.0, 0.0, MODEL.watchdog_kd)
    assert n.mode == Mode.DAMPING
    assert n.torque == pytest.approx(-MODEL.watchdog_kd * 1.5)


def test_reply_is_packed_before_the_command_applies() -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(command(0, 0, 100.0, 0, 0), 0.001, 0.0, 0.0)
    n.compute_torque(0.002, 0.2, 0.0)  # τ = 100 · (0 − 0.2) = −20 N·m
    reply = n.handle(command(0, 0, 0, 0, 0), 0.003, 0.2, 0.0)
    _, _, _, current = reply_of(reply)
    assert current == pytest.approx(-20.0 / MODEL.torque_constant, abs=float(RANGES.lsb("i")))
    assert n.kp == 0.0  # and the new command did take effect afterwards


def test_watchdog_trips_at_the_timeout_within_one_step() -> None:
    n = node()
    dt = 0.001
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(command(0.3, 0, 100.0, 2.0, 0), 0.0, 0.0, 0.0)
    timeout = MODEL.timeout_ms / 1000.0
    t = 0.0
    while n.mode == Mode.MOTOR:
        t += dt
        n.compute_torque(t, 0.0, 1.0)
    assert timeout <= t <= timeout + dt + 1e-12
    assert n.counters.watchdog_trips == 1
    assert n.compute_torque(t + dt, 0.0, 2.0) == pytest.approx(-MODEL.watchdog_kd * 2.0)
    n.handle(command(0.3, 0, 100.0, 2.0, 0), t + 2 * dt, 0.0, 0.0)
    assert n.mode == Mode.MOTOR


def test_no_initial_kick() -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    n.handle(command(1.0, 0, 500.0, 5.0, 10.0), 0.001, 0.0, 0.0)
    n.handle(EXIT_MOTOR_MODE, 0.002, 0.0, 0.0)
    n.handle(ENTER_MOTOR_MODE, 5.0, 0.4, 0.0)  # re-enabled much later, elsewhere
    assert n.compute_torque(5.001, 0.4, 0.0) == 0.0  # the stale command is not replayed


def test_set_zero_and_its_silence() -> None:
    n = node()
    assert n.handle(SET_ZERO, 1.0, 0.7, 0.0) is None
    assert n.handle(command(0, 0, 0, 0, 0), 1.0 + ZERO_SILENCE_S / 2, 0.7, 0.0) is None
    assert n.counters.silent_drops == 1
    _, p, _, _ = reply_of(n.handle(command(0, 0, 0, 0, 0), 1.0 + ZERO_SILENCE_S + 0.01, 0.9, 0))
    assert p == pytest.approx(0.2, abs=float(RANGES.lsb("p")))


@pytest.mark.parametrize(
    "frame",
    [b"\x01\x02", b"\x00" * 9, b"\xff" * 7 + b"\xfa", b""],
    ids=["short", "long", "unknown-special", "empty"],
)
def test_malformed_frames_are_counted_never_crash(frame: bytes) -> None:
    n = node()
    n.handle(ENTER_MOTOR_MODE, 0.0, 0.0, 0.0)
    assert n.handle(frame, 0.001, 0.0, 0.0) is None
    assert n.counters.malformed == 1
    assert n.mode == Mode.MOTOR
    assert np.isfinite(n.compute_torque(0.002, 0.0, 0.0))
