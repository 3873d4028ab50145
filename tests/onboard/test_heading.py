"""The robot's heading from its sensors agrees with the studio's from MuJoCo's link positions,
and the IMU receiver accepts whole, sane samples only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from onboard.heading import ChassisHeading, ImuReceiver, PoseReceiver
from shared.imu import encode_orientation, encode_rate
from shared.kinematics import chain_points, link_centres, link_frames
from shared.pose import encode_position
from shared.robot import load_robot


def _quaternion(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_link_frames_are_the_chain_of_chain_points(name: str) -> None:
    robot = load_robot(name)
    joints = np.random.default_rng(1).uniform(-1.0, 1.0, (5, robot.n_joints))
    centres, rotations = link_frames(robot, joints)
    np.testing.assert_allclose(centres, link_centres(chain_points(robot, joints)), atol=1e-12)
    assert np.allclose(rotations @ np.swapaxes(rotations, -1, -2), np.eye(3), atol=1e-12)


def test_heading_is_independent_of_where_the_imu_is() -> None:
    # Place the chain with a random head attitude; whichever link the IMU sits on, its
    # attitude and the joint angles give the same chassis heading.
    robot = load_robot("eels")
    rng = np.random.default_rng(2)
    joints = rng.uniform(-1.0, 1.0, robot.n_joints)
    _, rotations = link_frames(robot, joints[None])
    yaw = 0.7
    head = np.array(
        [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    )
    headings = []
    for link in range(robot.links.count):
        world = head @ rotations[0, link]
        q = _matrix_quaternion(world)
        moved = robot.model_copy(update={"imu": robot.imu.model_copy(update={"link": link})})
        headings.append(ChassisHeading(moved)(joints, q))
    assert max(headings) - min(headings) < 1e-12


def _matrix_quaternion(m: np.ndarray) -> np.ndarray:
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    if w > 1e-6:
        return np.array(
            [
                w,
                (m[2, 1] - m[1, 2]) / (4 * w),
                (m[0, 2] - m[2, 0]) / (4 * w),
                (m[1, 0] - m[0, 1]) / (4 * w),
            ]
        )
    raise AssertionError("pick another pose for this test")


def _frames(q: np.ndarray, w: np.ndarray, seq: int) -> list[tuple[int, bytes]]:
    return [(256, encode_orientation(q, seq)), (257, encode_rate(w, seq))]


def _receiver() -> ImuReceiver:
    imu = load_robot("eels").imu
    assert imu is not None
    return ImuReceiver(imu)


def test_receiver_accepts_a_whole_sane_sample_once() -> None:
    receiver = _receiver()
    q = np.array([0.5, 0.5, 0.5, 0.5])
    for can_id, data in _frames(q, np.zeros(3), 1):
        assert receiver.feed(can_id, data) is None
    got = receiver.take()
    assert got is not None and np.allclose(got, q, atol=1e-4)
    assert receiver.take() is None  # consumed


@pytest.mark.parametrize(
    ("q", "w", "reason"),
    [
        (np.array([math.nan, 0.0, 0.0, 1.0]), np.zeros(3), "not available"),
        (np.array([0.5, 0.0, 0.0, 0.0]), np.zeros(3), "non-unit"),
        (np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 31.0]), "angular rate"),
        (np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, math.nan, 0.0]), "not available"),
    ],
)
def test_receiver_rejects_garbage_with_a_reason(q: np.ndarray, w: np.ndarray, reason: str) -> None:
    receiver = _receiver()
    results = [receiver.feed(i, d) for i, d in _frames(q, w, 3)]
    assert results[0] is None and results[1] is not None and reason in results[1]
    assert receiver.take() is None and receiver.rejected == 1


def test_receiver_rejects_a_repeated_counter_and_an_unpaired_rate_frame() -> None:
    receiver = _receiver()
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for frame in _frames(q, np.zeros(3), 7):
        receiver.feed(*frame)
    assert receiver.take() is not None
    results = [receiver.feed(i, d) for i, d in _frames(q, np.zeros(3), 7)]
    assert results[1] is not None and "stale" in results[1]
    reason = receiver.feed(257, encode_rate(np.zeros(3), 8))  # no orientation frame first
    assert reason is not None and "pair" in reason
    assert receiver.feed(256, bytes(3)) is not None  # malformed: a rejected sample


def _pose_receiver() -> PoseReceiver:
    pose = load_robot("eels").pose
    assert pose is not None
    return PoseReceiver(pose)


def test_pose_receiver_accepts_fixes_and_forgets_stale_ones() -> None:
    receiver = _pose_receiver()
    assert receiver.feed(encode_position(1.0, 2.0, 1), now=0.0) is None
    assert receiver.newest(now=0.1, dt=0.01) == pytest.approx((1.0, 2.0), abs=1e-3)
    assert receiver.newest(now=0.6, dt=0.01) is None  # 50 cycles of 10 ms later: stale


@pytest.mark.parametrize(
    ("fix", "reason"),
    [
        ((math.nan, 2.0, 2), "not available"),
        ((1.0, 2.0, 1), "stale fix counter"),
        ((6.0, 2.0, 2), "jumped"),
    ],
)
def test_pose_receiver_rejects_garbage(fix: tuple[float, float, int], reason: str) -> None:
    receiver = _pose_receiver()
    receiver.feed(encode_position(1.0, 2.0, 1), now=0.0)
    got = receiver.feed(encode_position(*fix), now=0.1)
    assert got is not None and reason in got
    assert receiver.newest(now=0.1, dt=0.01) == pytest.approx((1.0, 2.0), abs=1e-3)


def test_a_fix_may_move_as_fast_as_the_robot_can() -> None:
    receiver = _pose_receiver()
    receiver.feed(encode_position(0.0, 0.0, 1), now=0.0)
    assert receiver.feed(encode_position(3.0, 0.0, 2), now=1.0) is None  # 3 m/s for 1 s
