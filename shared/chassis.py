"""The virtual chassis (Rollinson & Choset 2011): a body frame that ignores shape changes.

Module positions minus their centre of mass form P (module, 3); P = U S Vᵀ.  The frame's axes are
the right singular vectors (rows of Vᵀ; computed as the eigenvectors of PᵀP) in order of
singular value: axis 0 the long axis, axis 1 the second principal direction (in the ground
plane for a flat sidewinder), axis 2 = axis 0 × axis 1, so the frame is always right-handed.

SVD signs and, for repeated singular values, the axes themselves are arbitrary, so a frame is
made continuous with the previous one: a degenerate subspace takes the previous axes projected
into it, and an axis that turned more than 90° from its previous direction is flipped.  Without a
previous frame (the first step) the conventions are: axis 0 points from the tail module towards
the head module (world +x if they coincide); axis 1 is chosen so that axis 2 points up (world +z);
a straight chain, whose axes 1 and 2 are undefined, takes axis 2 as world +z made orthogonal to
axis 0 (world +y if axis 0 is vertical).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
DEGENERATE = 1e-6  # relative singular-value gap below which two axes are not distinguishable
_UP = np.array([0.0, 0.0, 1.0])
_WORLD_X = np.array([1.0, 0.0, 0.0])
_WORLD_Y = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class ChassisFrame:
    """Origin (3,) in m; ``axes`` (3, 3) with the frame's unit axes as rows; singular values."""

    origin: FloatArray
    axes: FloatArray
    singular_values: FloatArray

    @property
    def rotation(self) -> FloatArray:
        """World-from-chassis rotation matrix (axes as columns)."""
        return self.axes.T


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    # np.cross costs ~15 µs on 3-vectors; this runs every env step.
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def _unit(vector: FloatArray) -> FloatArray:
    return vector / math.sqrt(float(vector @ vector))


def _orthogonal_to(vector: FloatArray, reference: FloatArray, fallback: FloatArray) -> FloatArray:
    projected = reference - float(reference @ vector) * vector
    if float(projected @ projected) < 1e-18:
        projected = fallback - float(fallback @ vector) * vector
    return _unit(projected)


def _scatter(
    points: FloatArray, masses: FloatArray | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Origin (the weighted centre), and the eigenvalues (ascending) and eigenvectors (columns)
    of the 3×3 scatter PᵀP of the centred points P.  The right singular vectors of P are those
    eigenvectors and its singular values their square roots: the frame of an SVD of P at a
    third of its cost (this runs every env step)."""
    if masses is None:  # np.mean's own sum and division, without its wrapper's cost
        origin = np.add.reduce(points, axis=0) / points.shape[0]
    else:
        weights = np.asarray(masses, dtype=np.float64)
        origin = weights @ points / weights.sum()
    centred = points - origin
    eigenvalues, eigenvectors = np.linalg.eigh(centred.T @ centred)
    return origin, eigenvalues, eigenvectors


def virtual_chassis(
    points: FloatArray,
    masses: FloatArray | None = None,
    previous: ChassisFrame | None = None,
) -> ChassisFrame:
    """The virtual chassis of module positions ``points`` (module, 3), in metres.

    ``masses`` weight the centre of mass (equal if None); ``previous`` keeps the frame continuous.
    Raises ValueError for fewer than two modules or non-finite input.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
        raise ValueError(f"points must be (module >= 2, 3), got shape {points.shape}")
    if not np.isfinite(points.sum()):
        raise ValueError("points hold NaN or inf")
    origin, eigenvalues, eigenvectors = _scatter(points, masses)
    singular = np.sqrt(np.maximum(eigenvalues[::-1], 0.0))
    axes = eigenvectors[:, ::-1].T
    s0, s1, s2 = float(singular[0]), float(singular[1]), float(singular[2])
    scale = max(s0, 1e-12)
    first_split = (s0 - s1) / scale > DEGENERATE
    second_split = (s1 - s2) / scale > DEGENERATE

    if previous is None:
        axis0, axis1 = _first_axes(axes, first_split, second_split, points)
    else:
        axis0, axis1 = _continued_axes(axes, first_split, second_split, previous)
    axis2 = _cross(axis0, axis1)
    return ChassisFrame(
        origin=origin, axes=np.array([axis0, axis1, axis2]), singular_values=singular
    )


def _first_axes(
    axes: FloatArray, first_split: bool, second_split: bool, points: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Axes 0 and 1 without a previous frame, by the conventions in the module docstring."""
    if first_split:
        axis0 = axes[0]
    elif second_split:  # a disc: any in-plane direction is as long as any other
        axis0 = _project_onto(_WORLD_X, axes[:2])
    else:  # a blob
        axis0 = _WORLD_X
    if float(axis0 @ (points[0] - points[-1])) < 0:
        axis0 = -axis0
    if first_split and second_split:
        axis1 = _unit(axes[1] - float(axes[1] @ axis0) * axis0)
        if _cross(axis0, axis1)[2] < 0:
            axis1 = -axis1
    elif second_split:
        normal = axes[2] if axes[2][2] >= 0 else -axes[2]
        axis1 = _cross(normal, axis0)
    else:  # straight line (or blob): axis 2 as close to world up as it can be
        axis1 = _cross(_orthogonal_to(axis0, _UP, _WORLD_Y), axis0)
    return axis0, axis1


def _continued_axes(
    axes: FloatArray, first_split: bool, second_split: bool, previous: ChassisFrame
) -> tuple[FloatArray, FloatArray]:
    """Axes 0 and 1 kept continuous with the previous frame's."""
    prev0, prev1, prev2 = previous.axes
    if first_split:
        axis0 = axes[0]
    elif second_split:
        axis0 = _project_onto(prev0, axes[:2])
    else:
        axis0 = prev0
    if float(axis0 @ prev0) < 0:
        axis0 = -axis0
    if first_split and second_split:
        axis1 = axes[1]  # eigenvectors of a symmetric matrix: already orthonormal to axis 0
    elif second_split:  # axes 0 and 1 share a plane: axis 1 is the in-plane normal to 0
        axis1 = _unit(_cross(axes[2], axis0))
    else:  # axes 1 and 2 (or all) share a subspace: keep the previous axis 1 in it
        axis1 = _orthogonal_to(axis0, prev1, prev2)
    if float(axis1 @ prev1) < 0:
        axis1 = -axis1
    return axis0, axis1


def _project_onto(vector: FloatArray, basis: FloatArray) -> FloatArray:
    """``vector`` projected into the span of the orthonormal rows of ``basis``, normalised."""
    projected = basis.T @ (basis @ vector)
    return _unit(projected) if float(projected @ projected) > 1e-18 else basis[0]


def chassis_track(
    points: FloatArray, masses: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Virtual chassis of a whole trajectory ``points`` (time, module, 3), continuous in time.

    Returns origins (time, 3) and axes (time, 3, 3).
    """
    origins = np.empty((points.shape[0], 3))
    axes = np.empty((points.shape[0], 3, 3))
    frame: ChassisFrame | None = None
    for step, modules in enumerate(points):
        frame = virtual_chassis(modules, masses, frame)
        origins[step], axes[step] = frame.origin, frame.axes
    return origins, axes


def chassis_heading(points: FloatArray, masses: FloatArray | None = None) -> float:
    """Heading of a body with module positions ``points`` (module, 3), m: the yaw about world +z
    (counter-clockwise from world x, rad, in (−π, π]) of the virtual chassis's axis 0, the long
    axis pointing from the tail module towards the head (the first-frame convention, so a
    heading does not depend on what the body did before), projected onto the ground.  The one
    definition the studio measures and the robot steers by.

    Raises ValueError where that axis is vertical.
    """
    points = np.asarray(points, dtype=np.float64)
    axis = _long_axis(points, masses)
    if axis is None:  # no clear long axis: the full convention decides
        axis = virtual_chassis(points, masses).axes[0]
    if math.hypot(axis[0], axis[1]) < 1e-9:
        raise ValueError("the body's long axis is vertical: no heading")
    return math.atan2(float(axis[1]), float(axis[0]))


def _long_axis(points: FloatArray, masses: FloatArray | None) -> FloatArray | None:
    """Axis 0 of :func:`virtual_chassis` without a previous frame, the short way: when the
    largest singular value stands clear of the next (``first_split``), axis 0 is its singular
    vector turned to point from the tail module to the head, whatever the other axes do.  None
    otherwise, or for input :func:`virtual_chassis` would refuse."""
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
        return None
    _, eigenvalues, eigenvectors = _scatter(points, masses)
    lowest, middle, largest = eigenvalues.tolist()  # plain floats: cheaper than array calls
    if not math.isfinite(lowest + middle + largest):
        return None
    s0 = math.sqrt(max(largest, 0.0))
    s1 = math.sqrt(max(middle, 0.0))
    if (s0 - s1) / max(s0, 1e-12) <= DEGENERATE:
        return None
    axis = eigenvectors[:, 2]
    if float(axis @ (points[0] - points[-1])) < 0:
        axis = -axis
    return np.asarray(axis)


def roll_increment(previous_axes: FloatArray, axes: FloatArray) -> float:
    """Rotation about the long axis from one frame to the next, rad (right-handed about axis 0)."""
    before, after, long_axis = previous_axes[2], axes[2], axes[0]
    return math.atan2(float(_cross(before, after) @ long_axis), float(before @ after))
