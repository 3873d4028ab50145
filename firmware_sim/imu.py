"""The simulated IMU: the description's IMU link, measured from a plant that has bodies.

It is on whenever the description names an IMU and the plant can say where its links are (the
MuJoCo plant), as a real robot's IMU is always on.  Each sample, at the description's
``imu.rate_hz``, it reports the link's attitude and angular rate through the codec of
``shared.imu`` (which quantises them), with the errors of a six-axis unit, each configurable
(:class:`ImuErrors`):

* attitude noise: a random small rotation of ``attitude_noise`` rad (1σ per axis);
* rate noise: ``rate_noise`` rad/s (1σ per axis);
* yaw drift: the gyro's bias about world z is a random walk of ``bias_walk`` rad/s per √s,
  and the reported attitude turns about world z by its integral (a six-axis unit's fused yaw
  drifts with its gyro bias; roll and pitch are held by gravity);
* latency: the frames reach the bus ``latency`` s after the instant measured.

Faults (``firmware_sim.faults``, kind ``imu``) make it silent, stuck (repeating its last frames,
counter and all), send NaN or a non-unit quaternion, an impossible rate, or use a wrong ID.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from firmware_sim.faults import FaultInjector
from shared.imu import encode_orientation, encode_rate
from shared.robot import Imu

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ImuErrors:
    attitude_noise: float = 0.002  # rad, 1σ per axis
    rate_noise: float = 0.01  # rad/s, 1σ per axis
    bias_walk: float = 1e-4  # rad/s per √s, the yaw gyro bias's random walk
    latency: float = 0.005  # s
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("attitude_noise", "rate_noise", "bias_walk", "latency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"IMU {name} must be ≥ 0, got {value}")


def _multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _rotation(vector: FloatArray) -> FloatArray:
    """Quaternion of the rotation vector ``vector`` (rad)."""
    angle = math.sqrt(float(vector @ vector))
    if angle < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = vector / angle
    return np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis))


@dataclass
class ImuSim:
    """Samples in (:meth:`sample`), frames out with the instant they are due on the bus."""

    imu: Imu
    errors: ImuErrors = field(default_factory=ImuErrors)
    faults: FaultInjector | None = None
    seq: int = 0
    bias: float = 0.0  # rad/s, yaw gyro bias now
    drift: float = 0.0  # rad, yaw turned so far by the bias
    next_due: float = 0.0  # s, the next sample's instant
    _last: list[tuple[int, bytes]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.errors.seed)
        self.period = 1.0 / self.imu.rate_hz

    def sample(
        self, now: float, attitude: FloatArray, rate: FloatArray
    ) -> list[tuple[float, int, bytes]]:
        """At simulated time ``now``, with the link's true attitude (w, x, y, z) and angular
        rate (link axes, rad/s): the frames (due, CAN ID, data) of every sample due by now."""
        frames: list[tuple[float, int, bytes]] = []
        while now + 1e-12 >= self.next_due:
            step = self.period
            self.bias += self.errors.bias_walk * math.sqrt(step) * float(self.rng.normal())
            self.drift += self.bias * step
            frames.extend(self._frames(self.next_due, attitude, rate))
            self.next_due += step
        return frames

    def _frames(
        self, instant: float, attitude: FloatArray, rate: FloatArray
    ) -> list[tuple[float, int, bytes]]:
        e = self.errors
        due = instant + e.latency
        mode, wrong_id = (None, 0) if self.faults is None else self.faults.imu(instant)
        if mode == "silent":
            return []
        if mode == "stuck" and self._last:
            return [(due, can_id, data) for can_id, data in self._last]
        noise = _rotation(e.attitude_noise * self.rng.normal(size=3))
        yaw = _rotation(np.array([0.0, 0.0, self.drift]))
        measured = _multiply(yaw, _multiply(attitude, noise))
        gyro = rate + e.rate_noise * self.rng.normal(size=3)
        # The bias acts about world z; in the link's axes that is R(attitude)ᵀ ẑ.
        w, x, y, z = attitude
        world_z_in_link = np.array(
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
        )
        gyro = gyro + self.bias * world_z_in_link
        if mode == "nan":
            measured = np.array([math.nan, measured[1], measured[2], measured[3]])
        elif mode == "non_unit":
            measured = 0.5 * measured
        elif mode == "spin":
            gyro = np.array([0.0, 0.0, 3.0 * self.imu.max_angular_rate])
        self.seq += 1
        base = wrong_id if mode == "wrong_id" else self.imu.can_id
        frames = [
            (base, encode_orientation(measured, self.seq)),
            (base + 1, encode_rate(gyro, self.seq)),
        ]
        self._last = frames
        if self.faults is not None and mode is not None:
            self.faults.counts[f"imu_{mode}"] += 1
        return [(due, can_id, data) for can_id, data in frames]
