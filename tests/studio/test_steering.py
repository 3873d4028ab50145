"""The replay's steering hook and studio.gaits.steering: u = 0 is the gait as it is, a constant u
turns the robot as measured, and the heading hold steers the right way."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from onboard.steering import SteeringGains
from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.robustness import body_heading
from studio.gaits.steering import run_on_line, travel_angle
from studio.sim.physics import SnakePhysics
from studio.sim.replay import LINE_YAW_OFFSET, replay_gait

ROOT = Path(__file__).resolve().parents[2]
EELS = load_robot("eels")
GAIT = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json")


def test_u_zero_is_the_gait_as_it_is() -> None:
    plain = replay_gait(GAIT, EELS, duration=2.0)
    steered = replay_gait(GAIT, EELS, duration=2.0, steering=lambda physics: (0.0, 0.0))
    np.testing.assert_array_equal(plain.setpoint, steered.setpoint)
    assert plain.steering is None and steered.steering is not None


def _turn_rate(u: float) -> float:
    headings: list[float] = []

    def record(physics: SnakePhysics) -> None:
        headings.append(body_heading(physics.link_positions(), physics.link_masses()))

    replay = replay_gait(GAIT, EELS, duration=10.0, observer=record, steering=lambda p: (u, 0.0))
    running = replay.phase == "RUNNING"
    return float(np.polyfit(replay.time[running], np.unwrap(headings)[running], 1)[0])


def test_a_constant_steering_input_turns_the_robot() -> None:
    # Measured over 20 s: -1.74 °/s at u = -0.2 against -0.48 °/s at u = 0 (the gait's drift).
    assert math.degrees(_turn_rate(-0.2) - _turn_rate(0.0)) < -0.5


def test_the_heading_hold_steers_onto_a_turned_line() -> None:
    alpha = travel_angle(GAIT, EELS, duration=10.0)
    line = LINE_YAW_OFFSET + math.radians(-10.0)
    gains = SteeringGains(kp=2.0, ki=0.0, u_max=0.2, u_rate_max=0.2, period=2.0)
    free = run_on_line(GAIT, EELS, None, alpha, line, duration=10.0)
    held = run_on_line(GAIT, EELS, gains, alpha, line, duration=10.0)
    assert held.lateral_max < free.lateral_max
    assert held.u_max_used > 0.0
