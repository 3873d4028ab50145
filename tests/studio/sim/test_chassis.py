from __future__ import annotations

import numpy as np
import pytest

from shared.chassis import ChassisFrame, chassis_track, virtual_chassis
from shared.robot import load_robot
from studio.task.handmade import run_open_loop, serpentoid_sidewinding


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _snake(rng: np.random.Generator) -> np.ndarray:
    x = np.linspace(0, 4, 11)
    return np.c_[x, 0.4 * np.sin(1.3 * x + rng.uniform(0, 6)), 0.1 * np.sin(2.1 * x)]


def _assert_frame(axes: np.ndarray) -> None:
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)


def test_rotated_and_translated_body_gives_the_rotated_frame() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        body = _snake(rng)
        frame = virtual_chassis(body)
        rotation, shift = _rotation(rng), rng.normal(size=3)
        moved = body @ rotation.T + shift
        # Continuity with the rotated previous frame resolves the SVD's sign freedom.

        hint = ChassisFrame(frame.origin, frame.axes @ rotation.T, frame.singular_values)
        rotated = virtual_chassis(moved, previous=hint)
        np.testing.assert_allclose(rotated.origin, rotation @ frame.origin + shift, atol=1e-12)
        np.testing.assert_allclose(rotated.axes, frame.axes @ rotation.T, atol=1e-9)
        np.testing.assert_allclose(rotated.singular_values, frame.singular_values, atol=1e-9)
        _assert_frame(rotated.axes)


def test_axes_follow_singular_value_order_and_origin_is_the_centre_of_mass() -> None:
    body = np.c_[np.linspace(0, 4, 11), 0.5 * np.sin(np.linspace(0, 3, 11)), np.zeros(11)]
    masses = np.linspace(1, 3, 11)
    frame = virtual_chassis(body, masses)
    np.testing.assert_allclose(frame.origin, masses @ body / masses.sum())
    assert frame.singular_values[0] > frame.singular_values[1] > frame.singular_values[2]
    assert abs(frame.axes[0, 0]) > 0.9  # long axis along x
    np.testing.assert_allclose(frame.axes[2], [0, 0, 1], atol=1e-12)  # flat body: normal up


def test_straight_line_has_a_defined_frame() -> None:
    line = np.c_[np.linspace(0, 4, 11), np.zeros(11), np.full(11, 0.08)]
    frame = virtual_chassis(line)
    np.testing.assert_allclose(frame.axes[0], [-1, 0, 0], atol=1e-12)  # tail -> head
    np.testing.assert_allclose(frame.axes[2], [0, 0, 1], atol=1e-12)  # as up as possible
    _assert_frame(frame.axes)
    vertical = np.c_[np.zeros(11), np.zeros(11), np.linspace(0, 4, 11)]
    _assert_frame(virtual_chassis(vertical).axes)


def test_equal_singular_values_keep_the_previous_axes() -> None:
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.c_[np.cos(angles), np.sin(angles), np.zeros(12)]  # σ1 == σ2
    first = virtual_chassis(ring)
    _assert_frame(first.axes)
    np.testing.assert_allclose(abs(first.axes[2, 2]), 1.0, atol=1e-12)
    tilted = first.axes.copy()
    tilted[0] = [np.cos(0.3), np.sin(0.3), 0.0]
    tilted[1] = [-np.sin(0.3), np.cos(0.3), 0.0]

    kept = virtual_chassis(ring, previous=ChassisFrame(first.origin, tilted, first.singular_values))
    np.testing.assert_allclose(kept.axes[:2], tilted[:2], atol=1e-9)
    ball = np.random.default_rng(1).normal(size=(3, 3)) * 0 + np.eye(3)  # σ1 == σ2 == σ3
    _assert_frame(virtual_chassis(np.vstack([ball, -ball])).axes)


def test_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="module >= 2"):
        virtual_chassis(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="NaN"):
        virtual_chassis(np.full((4, 3), np.nan))


def test_no_flip_along_a_sidewinding_rollout() -> None:
    robot = load_robot("seels")
    run = run_open_loop(robot, serpentoid_sidewinding(robot), duration=15.0)
    axes = run.chassis_axes
    turn = np.einsum("tij,tij->ti", axes[1:], axes[:-1])  # cosine of each axis's step change
    assert turn.min() > np.cos(np.radians(10.0)), "an axis jumped by more than 10° in 10 ms"
    for a in axes[:: len(axes) // 10]:
        _assert_frame(a)


def test_track_matches_frame_by_frame() -> None:
    rng = np.random.default_rng(2)
    points = np.stack([_snake(rng) + np.array([0.0, 0.01 * k, 0.0]) for k in range(5)])
    origins, axes = chassis_track(points)
    frame = None
    for k in range(5):
        frame = virtual_chassis(points[k], previous=frame)
        np.testing.assert_array_equal(origins[k], frame.origin)
        np.testing.assert_array_equal(axes[k], frame.axes)
