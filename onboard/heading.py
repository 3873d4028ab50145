"""The robot's heading from its own sensors: the IMU's frames checked, and the virtual chassis
heading from the measured joint angles and the IMU link's orientation.

:class:`ImuReceiver` pairs the IMU's two frames by their sample counter (``shared.imu``) and
accepts a sample only when it is whole and sane; garbage is rejected with a reason and never
reaches the controller:

* a component that is not available (the sensor's NaN);
* a quaternion whose norm is off 1 by more than :data:`NORM_TOLERANCE`;
* an angular rate over the description's ``imu.max_angular_rate`` (no link of the robot turns
  that fast);
* a sample counter that did not move (a sensor that repeats its last frames is stuck).

:class:`ChassisHeading` places the chain by forward kinematics of the measured joint angles
(``shared.kinematics``), turns it so that the IMU link has the measured orientation, and takes
the heading of its virtual chassis (``shared.chassis.chassis_heading``), the definition the
studio measures every replay by.  numpy only.  Units: rad, rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from shared.chassis import chassis_heading
from shared.imu import orientation_values, rate_values
from shared.kinematics import ChainPose
from shared.pose import decode_position
from shared.robot import Imu, Pose, RobotDescription

FloatArray = npt.NDArray[np.float64]
Quaternion = tuple[float, float, float, float]  # w, x, y, z
NORM_TOLERANCE = 0.01  # |‖q‖ − 1| a sample may be off by (the codec's rounding is 1e-4)
JUMP_SLACK = 0.3  # m a position fix may move beyond max_speed × the time since the last


@dataclass
class ImuReceiver:
    """Frames in (:meth:`feed`), the newest accepted orientation out (:meth:`take`)."""

    imu: Imu
    accepted: int = 0
    rejected: int = 0
    last_reason: str | None = None  # why the newest complete sample was rejected, or None
    _pending: tuple[float, float, float, float, int] | None = None
    _last_seq: int | None = None
    _fresh: Quaternion | None = field(default=None, repr=False)

    def owns(self, arbitration_id: int) -> bool:
        return arbitration_id in (self.imu.can_id, self.imu.can_id + 1)

    def feed(self, arbitration_id: int, data: bytes) -> str | None:
        """One frame on either IMU ID; returns the reason a completed sample was rejected, or
        None (accepted, or not complete yet).  A malformed frame is a rejected sample."""
        try:  # the codec reads any bytes-like frame: no copy
            if arbitration_id == self.imu.can_id:
                self._pending = orientation_values(data)
                return None
            a, b, c, seq = rate_values(data)
        except ValueError as exc:
            return self._reject(str(exc))
        pending, self._pending = self._pending, None
        if pending is None or pending[4] != seq % 16:
            return self._reject(f"rate frame {seq} has no orientation frame to pair with")
        w, x, y, z, _ = pending
        # Plain floats: four- and three-vectors cost more as numpy calls than as arithmetic.
        norm = math.sqrt(w * w + x * x + y * y + z * z)  # NaN when a component is
        reason = self._check(norm, math.sqrt(a * a + b * b + c * c), seq)
        if reason is not None:
            return self._reject(reason)
        self._last_seq = seq
        self.accepted += 1
        self.last_reason = None
        self._fresh = (w / norm, x / norm, y / norm, z / norm)  # floats: no array per sample
        return None

    def _check(self, norm: float, speed: float, seq: int) -> str | None:
        """Why a whole sample of quaternion norm ``norm`` and rate magnitude ``speed`` is
        rejected, or None (the codec's components are finite or NaN, never infinite)."""
        if math.isnan(norm + speed):
            return "a component is not available (NaN)"
        if abs(norm - 1.0) > NORM_TOLERANCE:
            return f"non-unit quaternion (norm {norm:.4f})"
        if speed > self.imu.max_angular_rate:
            return f"angular rate {speed:.2f} rad/s, over {self.imu.max_angular_rate:g}"
        if seq == self._last_seq:
            return f"stale sample counter ({seq} again)"
        return None

    def _reject(self, reason: str) -> str:
        self.rejected += 1
        self.last_reason = reason
        return reason

    def take(self) -> Quaternion | None:
        """The orientation (w, x, y, z, unit) accepted since the last call, or None."""
        fresh, self._fresh = self._fresh, None
        return fresh


class ChassisHeading:
    """Virtual chassis heading (rad, (−π, π]) of the robot from measured joint angles (joint,)
    and the IMU link's world orientation (w, x, y, z)."""

    def __init__(self, robot: RobotDescription) -> None:
        if robot.imu is None:
            raise ValueError(f"robot {robot.name} names no IMU: it has no heading")
        self.robot = robot
        self.link = robot.imu.link
        self._pose = ChainPose(robot)

    def __call__(self, joints: FloatArray, quaternion: FloatArray | Quaternion) -> float:
        """Raises ValueError where the chassis's long axis is vertical."""
        centres, link_rotation = self._pose(joints, self.link)
        # World-from-head rotation: the IMU link's measured attitude, less the chain's own
        # rotation from the head to that link.
        base = _attitude(quaternion) @ link_rotation.T
        return chassis_heading(centres @ base.T)


def _attitude(quaternion: FloatArray | Quaternion) -> FloatArray:
    """Rotation matrix of a unit quaternion (w, x, y, z): ``shared.kinematics.
    quaternion_matrix`` for one, without its array stacking."""
    w, x, y, z = (float(c) for c in quaternion)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class PoseReceiver:
    """Position frames in (:meth:`feed`), the newest accepted fix out (:meth:`newest`).

    Rejected with a reason: a coordinate not available (NaN), a counter that did not move (a
    stuck source), and a jump: a fix farther from the last accepted one than ``max_speed`` could
    carry the robot in the time between them, plus :data:`JUMP_SLACK` for the fixes' noise."""

    pose: Pose
    accepted: int = 0
    rejected: int = 0
    _last: tuple[float, float, float] | None = None  # (x, y, clock s) of the last accepted fix
    _last_seq: int | None = None

    def owns(self, arbitration_id: int) -> bool:
        return arbitration_id == self.pose.can_id

    def feed(self, data: bytes, now: float) -> str | None:
        """One frame at clock ``now`` (s); the reason it was rejected, or None."""
        try:
            x, y, seq = decode_position(bytes(data))
        except ValueError as exc:
            self.rejected += 1
            return str(exc)
        reason = None
        if math.isnan(x) or math.isnan(y):
            reason = "a coordinate is not available (NaN)"
        elif seq == self._last_seq:
            reason = f"stale fix counter ({seq} again)"
        elif self._last is not None:
            jump = math.hypot(x - self._last[0], y - self._last[1])
            allowed = self.pose.max_speed * max(now - self._last[2], 0.0) + JUMP_SLACK
            if jump > allowed:
                reason = f"the fix jumped {jump:.2f} m (at most {allowed:.2f} m since the last)"
        if reason is not None:
            self.rejected += 1
            return reason
        self._last, self._last_seq = (x, y, now), seq
        self.accepted += 1
        return None

    def newest(self, now: float, dt: float) -> tuple[float, float] | None:
        """The last accepted fix, if it is younger than the description's ``stale_cycles``."""
        if self._last is None or now - self._last[2] > self.pose.stale_cycles * dt:
            return None
        return self._last[0], self._last[1]
