"""Heading hold in the studio's replay: the gait's direction of travel relative to its virtual
chassis, and a controller (``onboard.steering``) that steers the chassis heading onto a line.

The heading a robot can measure without a pose source is its virtual chassis's (joint angles and
an IMU on one link; here, the simulated link positions): the yaw of the long axis.  A sidewinder
travels at an angle to that axis, the gait's **travel angle** α, measured once on the nominal
replay (:func:`travel_angle`); the controller then holds ``chassis heading + α`` on the line's
direction.  No cross-track feedback: that needs a pose source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from onboard.steering import HeadingController, SteeringGains, wrap_angle
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.gaits.robustness import body_heading
from studio.sim.physics import ModelVariant, SnakePhysics
from studio.sim.replay import LINE_YAW_OFFSET, Replay, line_coordinates, replay_gait

FloatArray = npt.NDArray[np.float64]


def _circular_mean(angles: FloatArray) -> float:
    return math.atan2(float(np.sin(angles).mean()), float(np.cos(angles).mean()))


def travel_angle(gait: GaitFile, robot: RobotDescription, duration: float = 30.0) -> float:
    """α, rad: the direction of the chassis origin's travel over the RUNNING phase of the
    nominal replay, less the circular mean of the chassis heading over it."""
    headings: list[float] = []

    def record(physics: SnakePhysics) -> None:
        headings.append(body_heading(physics.link_positions(), physics.link_masses()))

    replay = replay_gait(gait, robot, duration=duration, observer=record)
    running = replay.phase == "RUNNING"
    origins = replay.chassis_origin[running]
    travel = origins[-1, :2] - origins[0, :2]
    return wrap_angle(
        math.atan2(float(travel[1]), float(travel[0])) - _circular_mean(np.array(headings)[running])
    )


@dataclass
class HeadingHold:
    """The replay's steering hook: chassis heading + α held on ``reference`` (world yaw, rad)."""

    controller: HeadingController
    alpha: float
    reference: float
    dt: float

    def __call__(self, physics: SnakePhysics) -> tuple[float, float]:
        heading = body_heading(physics.link_positions(), physics.link_masses()) + self.alpha
        return self.controller.update(wrap_angle(self.reference - heading), self.dt)


@dataclass(frozen=True)
class SteeredRun:
    distance: float  # m along the line
    lateral_max: float  # m
    lateral_final: float  # m
    u_max_used: float  # largest |u| commanded
    replay: Replay


def run_on_line(
    gait: GaitFile,
    robot: RobotDescription,
    gains: SteeringGains | None,
    alpha: float,
    line_yaw: float = LINE_YAW_OFFSET,
    variant: ModelVariant | None = None,
    duration: float = 30.0,
) -> SteeredRun:
    """Replay ``gait`` against a line through the start at world yaw ``line_yaw`` (the robot
    starts along world x), steered with ``gains`` (None: open-loop), on ``variant``'s model."""
    hook = None
    if gains is not None:
        dt = 1.0 / robot.control.command_rate_hz
        hook = HeadingHold(HeadingController(gains), alpha, line_yaw, dt)
    replay = replay_gait(gait, robot, duration=duration, variant=variant, steering=hook)
    along, across = line_coordinates(replay.chassis_origin, line_yaw)
    used = 0.0 if replay.steering is None else float(np.abs(replay.steering).max())
    lateral = np.abs(across)
    return SteeredRun(float(along[-1]), float(lateral.max()), float(across[-1]), used, replay)
