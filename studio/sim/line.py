"""A gait run against a line fixed in the world, steered or open-loop: the measure of heading hold
and line following in worlds the model does not know (``benchmarks/steering_hold.py``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.imu import ImuErrors
from firmware_sim.pose import PoseErrors
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.sim.physics import ModelVariant
from studio.sim.replay import (
    DEFAULT_DURATION,
    LINE_YAW_OFFSET,
    Replay,
    SteeringRun,
    line_coordinates,
    replay_gait,
)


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
    steer: bool,
    line_offset: float = 0.0,
    variant: ModelVariant | None = None,
    duration: float = DEFAULT_DURATION,
    imu: ImuErrors | None = None,
    pose: PoseErrors | None = None,
) -> SteeredRun:
    """Replay ``gait`` against a line through the start at ``line_offset`` rad from the gait's
    nominal line (the robot starts along world x, so it must turn onto it), steered on the
    line's heading (``steer``) or open-loop, on ``variant``'s model; the heading exact, or
    through a simulated IMU with ``imu``'s errors; with ``pose``, following the line on a
    simulated position source's fixes."""
    run = SteeringRun(heading_offset=line_offset, imu=imu, pose=pose) if steer else None
    replay = replay_gait(gait, robot, duration=duration, variant=variant, steering=run)
    along, across = line_coordinates(replay.chassis_origin, LINE_YAW_OFFSET + line_offset)
    used = 0.0 if replay.steering is None else float(np.abs(replay.steering).max())
    lateral = np.abs(across)
    return SteeredRun(float(along[-1]), float(lateral.max()), float(across[-1]), used, replay)


def distance_at(replay: Replay, line_offset: float, seconds: float) -> float:
    """m along the line ``line_offset`` rad from the gait's, ``seconds`` after arming (the end
    of the replay if it is shorter): the distance the hold bar compares with a policy's."""
    along, _ = line_coordinates(replay.chassis_origin, LINE_YAW_OFFSET + line_offset)
    return float(np.interp(seconds, replay.time, along))
