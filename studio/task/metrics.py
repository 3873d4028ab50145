"""Locomotion metrics, written once and used by tests, benchmarks, training and certification.

All take sampled trajectories (``(time, ...)`` arrays, SI units).  The sidewinding set the RL
issue needs grows here; these are the ones the model's regression tests use.  The joint-trajectory
events every gait row of the report counts (twists at their hard stops, :func:`windup_events`;
changes faster than the rate limit, :func:`jump_events`) are here too.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from itertools import pairwise
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.chassis import roll_increment
from shared.robot import RobotDescription
from studio.errors import FitError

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


def full_rolls(chassis_axes: FloatArray) -> int:
    """Whole turns of the virtual chassis about its long axis over a trajectory (time, 3, 3)."""
    total = sum(roll_increment(before, after) for before, after in pairwise(chassis_axes))
    return int(abs(total) // (2 * math.pi))


def spectral_concentration(trajectories: FloatArray, top: int = 3) -> float:
    """Share of the joints' oscillation energy in their ``top`` strongest frequencies.

    ``trajectories`` (time, joint) uniformly sampled.  Each joint is detrended (mean removed) and
    Hann-windowed; a peak counts with its two neighbouring FFT bins (window leakage).  Joints are
    weighted by their energy.  1.0 is a gait locked to ``top`` frequencies; broadband motion
    gives a small share.
    """
    x = trajectories - trajectories.mean(axis=0)
    window = np.hanning(x.shape[0])[:, None]
    power = np.abs(np.fft.rfft(x * window, axis=0)) ** 2
    power[0] = 0.0
    total = power.sum(axis=0)
    kept = np.zeros(power.shape[1])
    for joint in range(power.shape[1]):
        spectrum = power[:, joint].copy()
        for _ in range(top):
            peak = int(np.argmax(spectrum))
            low, high = max(peak - 1, 0), min(peak + 2, spectrum.size)
            kept[joint] += spectrum[low:high].sum()
            spectrum[low:high] = 0.0
    if total.sum() == 0:
        return 1.0
    return float(kept.sum() / total.sum())


# Thresholds of a real sidewinder (the RL issue's definitions).
SIDEWINDING_ANGLE_DEG = (60.0, 90.0)
MIN_MEAN_CONTACTS = 2.0
MAX_LINK_HEIGHT = 0.3  # m, link centre above the ground
MAX_FULL_ROLLS = 0
MIN_TRAVEL = 0.5  # m of net ground displacement below which a direction of travel means nothing


@dataclass(frozen=True)
class SidewindingReport:
    """The sidewinding metrics of one rollout (SI units); ``passes`` gates on the first four."""

    travel_angle_deg: float
    travel: float  # m, net ground displacement of the centre of mass after the warm-up
    mean_contacts: float
    max_link_height: float  # m
    full_rolls: int
    spectral_concentration: float  # share of energy in the top 3 frequencies (reported only)
    counting_speed: float  # m/s: distance along the line before termination / episode length
    distance: float  # m along the line
    lateral_divergence: float  # m, largest |d_t|
    max_abs_twist: float  # rad (0 for a robot without twist joints)
    steps: int

    @property
    def failures(self) -> list[str]:
        out = []
        low, high = SIDEWINDING_ANGLE_DEG
        if self.travel < MIN_TRAVEL:
            out.append(f"moved {self.travel:.2f} m: too little for a direction of travel")
        elif not low <= self.travel_angle_deg <= high:
            out.append(f"travels at {self.travel_angle_deg:.0f}° to its body (need {low:.0f}-90°)")
        if self.mean_contacts < MIN_MEAN_CONTACTS:
            out.append(f"{self.mean_contacts:.1f} links on the ground on average (need ≥ 2)")
        if self.max_link_height > MAX_LINK_HEIGHT:
            out.append(f"a link rose to {self.max_link_height:.2f} m (limit {MAX_LINK_HEIGHT} m)")
        if self.full_rolls > MAX_FULL_ROLLS:
            out.append(f"the body rolled over {self.full_rolls} times")
        return out

    @property
    def passes(self) -> bool:
        return not self.failures

    def as_dict(self) -> dict[str, float | int | bool]:
        values: dict[str, float | int | bool] = dict(asdict(self))
        values["passes"] = self.passes
        return values


def sidewinding_report(
    *,
    centre_of_mass: FloatArray,
    chassis_axes: FloatArray,
    link_heights: FloatArray,
    link_contacts: npt.NDArray[np.bool_],
    joint_positions: FloatArray,
    twist_joints: list[int],
    distance_along_line: FloatArray,
    lateral_distance: FloatArray,
    episode_duration: float,
    warm_up: int = 20,
) -> SidewindingReport:
    """Metrics of a rollout sampled at the policy rate; ``warm_up`` samples skipped for direction
    and spectrum (the start-up from the straight pose)."""
    start = min(warm_up, max(len(centre_of_mass) - 2, 0))
    twist = np.abs(joint_positions[:, twist_joints]).max() if twist_joints else 0.0
    distance = float(distance_along_line[-1])
    return SidewindingReport(
        travel_angle_deg=travel_angle_deg(centre_of_mass, chassis_axes, start),
        travel=float(np.linalg.norm(horizontal_displacement(centre_of_mass, start))),
        mean_contacts=float(link_contacts.sum(axis=1).mean()),
        max_link_height=float(link_heights.max()),
        full_rolls=full_rolls(chassis_axes),
        spectral_concentration=spectral_concentration(joint_positions[start:]),
        counting_speed=distance / episode_duration,
        distance=distance,
        lateral_divergence=float(np.abs(lateral_distance).max()),
        max_abs_twist=float(twist),
        steps=len(centre_of_mass),
    )


def power_share_below(trajectories: FloatArray, dt: float, cutoff_hz: float) -> float:
    """Share of the joints' oscillation power below ``cutoff_hz`` (``trajectories`` (time,
    joint) sampled every ``dt`` s; each joint detrended and Hann-windowed, joints weighted by
    their power).  A gait a few sines can carry has nearly all of it low; a vibration, little."""
    if trajectories.shape[0] < 4:
        return float("nan")
    x = trajectories - trajectories.mean(axis=0)
    window = np.hanning(x.shape[0])[:, None]
    power = np.abs(np.fft.rfft(x * window, axis=0)) ** 2
    frequency = np.fft.rfftfreq(x.shape[0], dt)
    power[0] = 0.0
    total = float(power.sum())
    if total == 0.0:
        return 1.0
    return float(power[frequency < cutoff_hz].sum() / total)


# --- events in a joint trajectory (every gait row of the report, ACF's own) ------------------


@dataclass(frozen=True)
class JointEvent:
    """One windup or jump, for tables and joint-angle plots."""

    joint: int  # index in robot order
    name: str
    time: float  # s: first sample at the stop (windup), or the keyframe a jump leaves
    value: float  # rad: the angle at the stop (windup), or the change (jump)
    limit: float  # rad: the stop reached (windup), or the change the rate limit allows (jump)


@dataclass(frozen=True)
class Detection:
    """What a detector found: ``events`` in time order."""

    kind: Literal["windup", "jump"]
    events: tuple[JointEvent, ...]

    @property
    def count(self) -> int:
        return len(self.events)

    @property
    def pairs(self) -> list[tuple[str, float]]:
        """(joint name, time s) of every event."""
        return [(e.name, e.time) for e in self.events]

    @property
    def joints(self) -> npt.NDArray[np.intp]:
        """Joint index of every event, (event,)."""
        return np.array([e.joint for e in self.events], dtype=np.intp)

    @property
    def times(self) -> FloatArray:
        """Time of every event, (event,) s."""
        return np.array([e.time for e in self.events], dtype=np.float64)


def joint_trajectory(
    t: FloatArray, q: FloatArray, robot: RobotDescription
) -> tuple[FloatArray, FloatArray]:
    """``t`` (time,) s and ``q`` (time, joint) rad as float arrays, checked: the robot's joint
    count, finite, ``t`` increasing (raises ValueError otherwise)."""
    t, q = np.asarray(t, dtype=np.float64), np.asarray(q, dtype=np.float64)
    if t.ndim != 1 or q.shape != (t.size, robot.n_joints):
        raise ValueError(f"need t (time,) and q (time, {robot.n_joints}); got {t.shape}, {q.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))) or np.any(np.diff(t) <= 0.0):
        raise ValueError("t must increase and t, q be finite")
    return t, q


def windup_events(
    t: FloatArray, q: FloatArray, robot: RobotDescription, tolerance: float = 0.01
) -> Detection:
    """Twist joints at their hard stops (±2π on EELS) within ``tolerance`` rad, in ``q`` (time,
    joint) rad at times ``t`` (s): one event per contact, at its first sample.  Raises
    ValueError on malformed arrays or a negative tolerance."""
    t, q = joint_trajectory(t, q, robot)
    if not tolerance >= 0.0:
        raise FitError(f"tolerance is rad ≥ 0, got {tolerance}")
    events = []
    for j, joint in enumerate(robot.joints):
        if joint.kind != "twist":
            continue
        for stop, at in (
            (joint.position_limit[0], q[:, j] <= joint.position_limit[0] + tolerance),
            (joint.position_limit[1], q[:, j] >= joint.position_limit[1] - tolerance),
        ):
            for i in np.flatnonzero(at & ~np.concatenate([[False], at[:-1]])):
                events.append(JointEvent(j, joint.name, float(t[i]), float(q[i, j]), stop))
    return Detection("windup", tuple(sorted(events, key=lambda e: (e.time, e.joint))))


def jump_events(
    keyframe_t: FloatArray, keyframe_q: FloatArray, robot: RobotDescription
) -> Detection:
    """Joints whose angle changes between consecutive keyframes (times (K,) s, angles (K, joint)
    rad) by more than their set-point rate limit × the time between them allows.  Raises
    ValueError on malformed arrays."""
    t, q = joint_trajectory(keyframe_t, keyframe_q, robot)
    change = np.diff(q, axis=0)
    allowed = np.diff(t)[:, None] * robot.velocity_limits()[None, :]
    events = [
        JointEvent(
            int(j), robot.joints[j].name, float(t[k]), float(change[k, j]), float(allowed[k, j])
        )
        for k, j in zip(*np.nonzero(np.abs(change) > allowed), strict=True)
    ]
    return Detection("jump", tuple(events))
