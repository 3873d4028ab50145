"""Forward kinematics of a chain from its description: where every link is, given the joints.

The same chain the MJCF builder makes (``shared.mjcf``): link 0 (the head) at the base pose, each
link along its local +x, link k + 1 at the tip of link k, turned by the joints of assembly k in
description order (an EELS twist turns the bend axis that follows it).  Vectorised over time.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from shared.robot import RobotDescription

FloatArray = npt.NDArray[np.float64]


def quaternion_matrix(quaternion: FloatArray) -> FloatArray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in w, x, y, z order."""
    w, x, y, z = np.moveaxis(np.asarray(quaternion, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _axis_rotation(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rodrigues: rotations (time, 3, 3) by ``angle`` (time,) about the unit ``axis`` (3,)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    rotations: FloatArray = np.eye(3) + s * k + (1 - c) * (k @ k)
    return rotations


def chain_points(
    robot: RobotDescription, joints: FloatArray, base_pose: FloatArray | None = None
) -> FloatArray:
    """Joint-centre points along the chain, (time, links + 1, 3): link k runs from point k to
    point k + 1.  ``joints`` (time, joint) rad; ``base_pose`` (time, 7) head position and
    quaternion (w, x, y, z), or None / NaN rows for the head at the origin along +x."""
    joints = np.atleast_2d(np.asarray(joints, dtype=np.float64))
    steps = joints.shape[0]
    position = np.zeros((steps, 3))
    rotation = np.tile(np.eye(3), (steps, 1, 1))
    if base_pose is not None:
        pose = np.atleast_2d(np.asarray(base_pose, dtype=np.float64))
        known = np.all(np.isfinite(pose), axis=1)
        position[known] = pose[known, :3]
        rotation[known] = quaternion_matrix(pose[known, 3:])
    length = robot.links.length
    by_assembly: dict[int, list[int]] = {}
    for index, joint in enumerate(robot.joints):
        by_assembly.setdefault(joint.assembly, []).append(index)
    points = [position]
    for link in range(robot.links.count):
        position = position + length * rotation[:, :, 0]
        points.append(position)
        for index in by_assembly.get(link, []):
            axis = np.asarray(robot.joints[index].axis, dtype=np.float64)
            rotation = rotation @ _axis_rotation(axis, joints[:, index])
    return np.stack(points, axis=1)


def link_frames(robot: RobotDescription, joints: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Every link's centre (time, links, 3) and world-from-link rotation (time, links, 3, 3) for
    ``joints`` (time, joint) rad, with the head at the origin along +x: the chain of
    :func:`chain_points` (the same products, in the same order)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=np.float64))
    steps = joints.shape[0]
    position = np.zeros((steps, 3))
    rotation = np.tile(np.eye(3), (steps, 1, 1))
    length = robot.links.length
    by_assembly: dict[int, list[int]] = {}
    for index, joint in enumerate(robot.joints):
        by_assembly.setdefault(joint.assembly, []).append(index)
    centres, rotations = [], []
    for link in range(robot.links.count):
        step = length * rotation[:, :, 0]
        centres.append(position + 0.5 * step)
        rotations.append(rotation)
        position = position + step
        for index in by_assembly.get(link, []):
            axis = np.asarray(robot.joints[index].axis, dtype=np.float64)
            rotation = rotation @ _axis_rotation(axis, joints[:, index])
    return np.stack(centres, axis=1), np.stack(rotations, axis=1)


class ChainPose:
    """:func:`link_frames` for one pose at a time, fast enough for every command cycle: the
    joints' axis matrices are computed once, a pose costs one vectorised Rodrigues over all
    joints and one 3 × 3 product per joint (the same products in the same order)."""

    def __init__(self, robot: RobotDescription) -> None:
        axes = np.array([j.axis for j in robot.joints], dtype=np.float64)
        k = np.zeros((axes.shape[0], 3, 3))
        k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
        k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axes[:, 2], -axes[:, 1], axes[:, 0]
        self._k, self._k2 = k, k @ k
        self._length = robot.links.length
        self._count = robot.links.count
        by_assembly: dict[int, list[int]] = {}
        for index, joint in enumerate(robot.joints):
            by_assembly.setdefault(joint.assembly, []).append(index)
        self._after_link = [by_assembly.get(link, []) for link in range(robot.links.count)]
        self._rotations = np.empty((self._count, 3, 3))  # scratch: each link's rotation
        self._starts = np.zeros((self._count, 3))  # scratch: row 0 stays the head's start

    def __call__(self, joints: FloatArray, link: int) -> tuple[FloatArray, FloatArray]:
        """Link centres (links, 3) with the head at the origin along +x, and link ``link``'s
        rotation (3, 3), for joint angles ``joints`` (joint,) rad."""
        q = np.asarray(joints, dtype=np.float64)
        turns = (
            np.eye(3)
            + np.sin(q)[:, None, None] * self._k
            + (1.0 - np.cos(q))[:, None, None] * self._k2
        )
        # Only the rotations are a chain of products; the positions are then sums over the
        # links' axes in one go (the same additions in the same order as link by link).
        rotation = np.eye(3)
        rotations = self._rotations
        for index, joints_after in enumerate(self._after_link):
            rotations[index] = rotation
            for joint in joints_after:
                rotation = rotation @ turns[joint]
        axes = rotations[:, :, 0]
        starts = self._starts
        np.cumsum(self._length * axes[:-1], axis=0, out=starts[1:])
        centres = starts + (0.5 * self._length) * axes
        chosen = rotations[link].copy()
        return centres, chosen


def link_centres(points: FloatArray) -> FloatArray:
    """Midpoints of the links, (time, links, 3), from :func:`chain_points`."""
    return 0.5 * (points[:, :-1] + points[:, 1:])
