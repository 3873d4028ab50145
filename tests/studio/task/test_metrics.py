"""The sidewinding metrics pass the hand-made sidewinders and fail rolling or hopping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.robot import load_robot
from studio.task.handmade import run_open_loop, serpentoid_sidewinding
from studio.task.metrics import (
    full_rolls,
    sidewinding_report,
    spectral_concentration,
    travel_angle_deg,
)


def _report_of_open_loop():  # type: ignore[no-untyped-def]
    robot = load_robot("seels")
    run = run_open_loop(robot, serpentoid_sidewinding(robot), duration=30.0)
    every = 5  # 100 Hz samples down to the 20 Hz policy rate
    com = run.centre_of_mass[::every]
    direction = np.array([0.0, 1.0])
    along = (com[:, :2] - com[0, :2]) @ direction
    across = np.abs((com[:, :2] - com[0, :2]) @ np.array([1.0, 0.0]))
    heights = np.full((len(com), 11), 0.08)
    return sidewinding_report(
        centre_of_mass=com,
        chassis_axes=run.chassis_axes[::every],
        link_heights=heights,
        link_contacts=np.ones((len(com), 11), dtype=bool),
        joint_positions=run.joint_positions[::every],
        twist_joints=[],
        distance_along_line=along,
        lateral_distance=across,
        episode_duration=30.0,
    )


def test_open_loop_sidewinder_passes() -> None:
    report = _report_of_open_loop()
    assert report.passes, report.failures
    assert report.travel_angle_deg > 80
    assert report.spectral_concentration > 0.9
    assert abs(report.counting_speed) > 0.3
    assert report.full_rolls == 0


def _rolling_axes(turns: float, steps: int = 600) -> np.ndarray:
    angles = np.linspace(0, 2 * math.pi * turns, steps)
    axes = np.zeros((steps, 3, 3))
    axes[:, 0] = [1.0, 0.0, 0.0]
    axes[:, 1] = np.c_[np.zeros(steps), np.cos(angles), np.sin(angles)]
    axes[:, 2] = np.c_[np.zeros(steps), -np.sin(angles), np.cos(angles)]
    return axes


def test_full_rolls_counts_whole_turns_either_way() -> None:
    assert full_rolls(_rolling_axes(3.4)) == 3
    assert full_rolls(_rolling_axes(-2.2)) == 2
    assert full_rolls(_rolling_axes(0.9)) == 0


def _constructed(**overrides):  # type: ignore[no-untyped-def]
    steps = 600
    t = np.arange(steps) * 0.05
    com = np.c_[np.zeros(steps), 0.5 * t, np.full(steps, 0.1)]
    values = {
        "centre_of_mass": com,
        "chassis_axes": np.tile(np.eye(3), (steps, 1, 1)),
        "link_heights": np.full((steps, 11), 0.08),
        "link_contacts": np.ones((steps, 11), dtype=bool),
        "joint_positions": 0.5 * np.sin(2 * math.pi * 0.5 * t)[:, None] * np.ones((1, 20)),
        "twist_joints": [],
        "distance_along_line": 0.5 * t,
        "lateral_distance": np.zeros(steps),
        "episode_duration": 30.0,
    }
    values.update(overrides)
    return sidewinding_report(**values)


def test_constructed_sidewinder_passes_and_rolling_or_hopping_fails() -> None:
    assert _constructed().passes
    rolling = _constructed(chassis_axes=_rolling_axes(5.0))
    assert not rolling.passes
    assert any("rolled" in f for f in rolling.failures)
    steps = 600
    contacts = np.zeros((steps, 11), dtype=bool)
    contacts[:, 5] = True  # about one link on the ground
    heights = np.full((steps, 11), 0.08)
    heights[::10, :] = 0.6  # links up to 0.6 m high
    hopping = _constructed(link_contacts=contacts, link_heights=heights)
    assert not hopping.passes
    assert any("links on the ground" in f for f in hopping.failures)
    assert any("rose to 0.60 m" in f for f in hopping.failures)
    along_body = _constructed(
        centre_of_mass=np.c_[0.5 * np.arange(steps) * 0.05, np.zeros(steps), np.zeros(steps)]
    )
    assert any("to its body" in f for f in along_body.failures)
    still = _constructed(centre_of_mass=np.zeros((steps, 3)))
    assert any("too little" in f for f in still.failures)


def test_counting_speed_divides_by_the_whole_episode() -> None:
    short = _constructed(
        distance_along_line=np.linspace(0, 3.0, 100),
        centre_of_mass=np.c_[np.zeros(100), np.linspace(0, 3, 100), np.zeros(100)],
        chassis_axes=np.tile(np.eye(3), (100, 1, 1)),
        link_heights=np.full((100, 11), 0.08),
        link_contacts=np.ones((100, 11), dtype=bool),
        joint_positions=np.zeros((100, 20)),
        lateral_distance=np.zeros(100),
    )
    assert short.counting_speed == pytest.approx(0.1)  # 3 m before termination / 30 s


def test_spectral_concentration() -> None:
    t = np.arange(600) * 0.05
    pure = np.sin(2 * math.pi * 0.5 * t)[:, None] * np.ones((1, 4))
    assert spectral_concentration(pure) > 0.99
    noise = np.random.default_rng(0).normal(size=(600, 4))
    assert spectral_concentration(noise) < 0.1


def test_travel_angle() -> None:
    axes = np.tile(np.eye(3), (10, 1, 1))
    sideways = np.c_[np.zeros(10), np.linspace(0, 1, 10), np.zeros(10)]
    assert travel_angle_deg(sideways, axes) == pytest.approx(90.0)
    along = np.c_[np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)]
    assert travel_angle_deg(along, axes) == pytest.approx(0.0, abs=1e-6)
