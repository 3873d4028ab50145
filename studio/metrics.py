"""Locomotion metrics, written once and used by tests, benchmarks, training and certification.

All take sampled trajectories (``(time, ...)`` arrays, SI units).  The sidewinding set the RL
issue needs grows here; these are the ones the model's regression tests use.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def horizontal_displacement(centre_of_mass: FloatArray, start: int = 0) -> FloatArray:
    """Ground-plane displacement of the centre of mass from sample ``start`` to the end, m."""
    return np.asarray(centre_of_mass[-1, :2] - centre_of_mass[start, :2])


def average_speed(centre_of_mass: FloatArray, time: FloatArray, start: int = 0) -> float:
    """Straight-line ground speed of the centre of mass from sample ``start`` to the end, m/s."""
    elapsed = float(time[-1] - time[start])
    if elapsed <= 0:
        raise ValueError("need at least two samples after start")
    return float(np.linalg.norm(horizontal_displacement(centre_of_mass, start))) / elapsed


def travel_angle_deg(centre_of_mass: FloatArray, chassis_axes: FloatArray, start: int = 0) -> float:
    """Angle between the direction of travel and the chassis long axis, degrees in [0, 90].

    The long axis is averaged over the samples (its sign is kept continuous by the chassis); 90°
    is pure broadside motion, the signature of sidewinding; 0° is moving along the body.
    """
    travel = horizontal_displacement(centre_of_mass, start)
    axis = chassis_axes[start:, 0, :2].mean(axis=0)
    norms = float(np.linalg.norm(travel)) * float(np.linalg.norm(axis))
    if norms == 0.0:
        return float("nan")
    cosine = abs(float(travel @ axis)) / norms
    return math.degrees(math.acos(min(1.0, cosine)))
