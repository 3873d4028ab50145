"""Closed-loop replay of a gait file in MuJoCo, commanded exactly as the onboard executor does.

The executor's schedule (``onboard.schedule``: ramp-in from the measured pose, the gait, ramp-out to
zero) at the robot's command rate (the only one its executor runs at), through the onboard guards
(``studio.sim.physics.SnakePhysics``), into the PD actuators. The robot starts at rest, straight,
heading along world x; the heading line is the line-following task's
(``LineFollowConfig.line_yaw_offset`` from the body axis, through the starting centre of the
links), so a replay's distance is comparable with the RL rollout's.

:func:`line_coordinates` is also how the demo measures the robot on the bus (firmware_sim's
ground truth), so both sides are measured by one function.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from firmware_sim.imu import ImuErrors, ImuSim
from firmware_sim.pose import PoseErrors, PoseSim
from onboard.heading import ChassisHeading, ImuReceiver, PoseReceiver, Quaternion
from onboard.schedule import RAMP_IN, RUNNING, RampWindows, schedule_target
from onboard.steering import Steerer
from shared.gaiteval import coefficients, evaluate
from shared.gaitfile import GaitFile, ReplayMetrics, Steering
from shared.kinematics import quaternion_matrix
from shared.robot import RobotDescription
from shared.steering import TaperShape
from studio.sim.cluster import work_pool
from studio.sim.physics import DivergenceError, ModelVariant, SnakePhysics
from studio.sim.planned import GiveUp, run_planned, schedule_cycles

FloatArray = npt.NDArray[np.float64]
# s of gait a replay covers unless told otherwise: a "periodic" file's, a search candidate's,
# a robustness draw's, a line run's (one definition: the others import it)
DEFAULT_DURATION = 30.0
# rad: the heading line relative to the robot's initial body axis (a sidewinder moves sideways);
# the task's default (``studio.task.config.LineFollowConfig.line_yaw_offset``) is this.
LINE_YAW_OFFSET = math.pi / 2


def link_centre(links: FloatArray, masses: FloatArray) -> FloatArray:
    """Mass-weighted centre of the link centres, (..., 3): the virtual chassis origin."""
    return np.tensordot(masses / masses.sum(), links, axes=([0], [-2]))


def line_coordinates(
    origins: FloatArray, line_yaw_offset: float = LINE_YAW_OFFSET
) -> tuple[FloatArray, FloatArray]:
    """(along, across) of chassis origins (time, 3) relative to the heading line through the
    first one, at ``line_yaw_offset`` from world x (the robot's initial body axis), m."""
    direction = np.array([math.cos(line_yaw_offset), math.sin(line_yaw_offset)])
    relative = origins[:, :2] - origins[0, :2]
    along = relative @ direction
    across = relative[:, 1] * direction[0] - relative[:, 0] * direction[1]
    return along, across


# Per cycle: (an IMU sample was accepted, the heading from the newest one on demand).
HeadingSource = Callable[[SnakePhysics], tuple[bool, Callable[[], float | None]]]
# Per cycle: the newest fresh position fix, on demand.
PositionSource = Callable[[SnakePhysics], Callable[[], tuple[float, float] | None]]


@dataclass(frozen=True)
class SteeringRun:
    """How a replay steers a gait with a steering block (``onboard.steering.Steerer``, the
    executor's path).  Closed loop by default: the heading (the IMU link's attitude and the
    joint angles, ``onboard.heading``, without sensor errors) held on the gait's line turned by
    ``heading_offset`` rad.  With ``request``, u*(t) (t in s since the ramp-in began) is asked
    of the input shaper instead of the controller, in RUNNING: calibration and the worst
    admissible patterns of certification.  ``block`` replaces the gait's steering block."""

    heading_offset: float = 0.0
    request: Callable[[float], float] | None = None
    block: Steering | None = None
    # (t s since the ramp-in began, rad): a commanded heading change, as an operator turns it.
    turn: tuple[float, float] | None = None
    # Line following: position fixes from a simulated source (firmware_sim.pose: plant truth,
    # noise, latency) through the robot's receiver; None: heading hold only.
    pose: PoseErrors | None = None
    # The heading through a simulated IMU (firmware_sim.imu: noise, bias walk, latency, the
    # codec's quantisation, the robot's receiver checks) instead of the exact attitude.
    imu: ImuErrors | None = None
    # Waypoints (m, in the frame of the line held at arming: ``Steerer.follow_waypoints``).
    waypoints: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Replay:
    """What the replay did; arrays at the command rate, (time, ...)."""

    time: FloatArray  # (T,) s since the ramp-in began; row 0 is the state before it
    phase: npt.NDArray[np.str_]  # (T,) ARMED (row 0), RAMP_IN, RUNNING or RAMP_OUT
    setpoint: FloatArray  # (T, J) rad, after the guards
    position: FloatArray  # (T, J) rad, measured
    torque: FloatArray  # (T, J) N·m
    chassis_origin: FloatArray  # (T, 3) m
    guard_clamps: int
    diverged: str | None
    steering: FloatArray | None = None  # (T,) the steering input u, when the replay steered
    # (T,) rad: reference − heading − travel angle, as the controller last saw it (NaN before)
    heading_error: FloatArray | None = None
    # Why the replay was stopped short (``replay_gait``'s ``give_up``): it ends there; or None.
    gave_up: str | None = None

    def metrics(self) -> ReplayMetrics:
        along, across = line_coordinates(self.chassis_origin)
        duration = float(self.time[-1]) if self.time.size else 0.0
        return ReplayMetrics(
            duration=max(duration, 1e-9),
            distance=float(along[-1]),
            speed=float(along[-1]) / max(duration, 1e-9),
            lateral_divergence=float(np.abs(across).max()),
            peak_torque=float(np.abs(self.torque).max()),
            max_tracking_error=float(np.abs(self.setpoint - self.position).max()),
            guard_clamps=self.guard_clamps,
        )


def _steerer(
    gait: GaitFile,
    robot: RobotDescription,
    physics: SnakePhysics,
    steering: SteeringRun | None,
    dt: float,
) -> tuple[Steerer | None, TaperShape | None, HeadingSource]:
    """The steering path of a replay, its reference set from the pose at arming."""
    imu = robot.imu
    block = None if steering is None else (steering.block or gait.steering)
    if steering is None or block is None or imu is None:
        if steering is not None:
            raise ValueError(
                f"gait {gait.gait_id} cannot steer: "
                + ("it has no steering block" if block is None else f"{robot.name} has no IMU")
            )
        return None, None, lambda physics: (False, lambda: None)
    chassis = ChassisHeading(robot)

    def exact(p: SnakePhysics) -> float | None:
        return chassis(p.joint_positions(), p.link_attitudes()[imu.link])

    heading: HeadingSource = (
        (lambda p: (True, lambda: exact(p)))
        if steering.imu is None
        else _imu_heading(robot, chassis, steering.imu)
    )

    steerer = Steerer(block, dt, imu.stale_cycles)
    at_arming = exact(physics)
    if at_arming is None:  # pragma: no cover - exact() always has a heading for a flat start
        raise ValueError("no heading at arming")
    steerer.hold_line(at_arming, steering.heading_offset)
    if steering.waypoints:
        steerer.follow_waypoints(steering.waypoints)
    return steerer, TaperShape.of(block), heading


def _pose_position(robot: RobotDescription, errors: PoseErrors, dt: float) -> PositionSource:
    """Position fixes as the robot gets them: firmware_sim's source, due after its latency,
    through the executor's receiver (``onboard.heading.PoseReceiver``)."""
    pose = robot.pose
    if pose is None:
        raise ValueError(f"robot {robot.name} names no pose source: it cannot follow a line")
    sim, receiver = PoseSim(pose, errors), PoseReceiver(pose)
    queue: list[tuple[float, int, bytes]] = []

    def position(p: SnakePhysics) -> Callable[[], tuple[float, float] | None]:
        queue.extend(sim.sample(p.time, p.link_positions().mean(axis=0)))
        while queue and queue[0][0] <= p.time + 1e-12:
            _, _, data = queue.pop(0)
            receiver.feed(data, p.time)
        fix = receiver.newest(p.time, dt)
        return lambda: fix

    return position


def _imu_heading(
    robot: RobotDescription, chassis: ChassisHeading, errors: ImuErrors
) -> HeadingSource:
    """The heading as the robot gets it: firmware_sim's IMU frames, due after their latency,
    through the executor's receiver (``onboard.heading``), then the chassis."""
    imu = robot.imu
    if imu is None:  # pragma: no cover - checked by the caller
        raise ValueError(f"{robot.name} has no IMU")
    sim, receiver = ImuSim(imu, errors), ImuReceiver(imu)
    queue: list[tuple[float, int, bytes]] = []
    newest: list[Quaternion] = []

    def heading(p: SnakePhysics) -> tuple[bool, Callable[[], float | None]]:
        attitude = p.link_attitudes()[imu.link]
        world_rate, _ = p.link_velocities()
        rate = quaternion_matrix(attitude).T @ world_rate[imu.link]
        queue.extend(sim.sample(p.time, attitude, rate))
        while queue and queue[0][0] <= p.time + 1e-12:
            _, can_id, data = queue.pop(0)
            receiver.feed(can_id, data)
        sample = receiver.take()
        if sample is not None:
            newest[:] = [sample]
        joints = p.joint_positions()
        return sample is not None, lambda: chassis(joints, newest[0]) if newest else None

    return heading


def _steer_cycle(
    steerer: Steerer,
    steering: SteeringRun,
    heading: HeadingSource,
    position: PositionSource | None,
    physics: SnakePhysics,
    phase: str,
    t: float,
    dt: float,
) -> tuple[float, float]:
    """One cycle's (u, u̇): a commanded turn when due, then the request pattern or the loop."""
    if steering.turn is not None and t >= steering.turn[0] and not steerer.turned:
        steerer.turn(steering.turn[1])
    steers = phase == RUNNING or (phase == RAMP_IN and steerer.steering.steer_in_ramp_in)
    if steering.request is not None and steers:
        return steerer.shaper.step(steering.request(t), dt)
    fresh, measure = heading(physics)
    return steerer.update(phase, fresh, measure, position(physics) if position else None)


def replay_gait(
    gait: GaitFile,
    robot: RobotDescription,
    duration: float | None = None,
    variant: ModelVariant | None = None,
    observer: Callable[[SnakePhysics], None] | None = None,
    steering: SteeringRun | None = None,
    planned: bool = True,
    give_up: GiveUp | None = None,
) -> Replay:
    """Ramp-in, ``duration`` s of gait (default: the file's, or 30 s when periodic), ramp-out.

    ``variant``: a perturbed model (``studio.sim.physics.ModelVariant``); None, the description's.
    ``observer`` is called with the physics once per row of the returned replay (the state
    before the ramp-in, then after every command cycle), to record what the replay does not.
    ``steering`` steers the gait by its steering block (:class:`SteeringRun`; the robot needs
    an IMU), from the physics as it stands at each cycle, as the executor reads its sensors;
    u is in the replay's ``steering`` column.  Raises ValueError when it cannot steer.

    An open-loop replay (no steering, no observer) is planned in advance
    (``studio.sim.planned``); ``planned=False`` runs it cycle by cycle instead, with the same
    result to the bit.  ``give_up`` (``studio.sim.planned.GiveUp``) may stop a planned replay
    short once it already fails (``gave_up`` says why); other replays run in full.
    """
    if duration is None:
        duration = gait.duration if isinstance(gait.duration, float) else DEFAULT_DURATION
    physics = SnakePhysics(robot, variant=variant, command_law=gait.command_law)
    if planned and steering is None and observer is None:
        return _planned_replay(physics, gait, robot, duration, give_up)
    c = coefficients(gait)
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    dt = physics.command_dt
    start = physics.joint_positions()
    masses = physics.link_masses()
    rows: dict[str, list[object]] = {
        "t": [0.0],
        "phase": ["ARMED"],
        "sp": [start],
        "q": [start],
        "tau": [np.zeros(robot.n_joints)],
        "origin": [link_centre(physics.link_positions(), masses)],
        "u": [0.0],
        "error": [math.nan],
    }
    if observer is not None:
        observer(physics)
    diverged = None
    steerer, shape, heading = _steerer(gait, robot, physics, steering, dt)
    position = None
    if steering is not None and steering.pose is not None:
        position = _pose_position(robot, steering.pose, dt)
    u = 0.0
    # The executor's own sequencing and command law (onboard.schedule), at each cycle's instant.
    for t, phase, t_ramp in schedule_cycles(gait, duration, dt):
        phi, phi_dot = evaluate(c, t)
        if steerer is not None and shape is not None and steering is not None:
            u, u_dot = _steer_cycle(steerer, steering, heading, position, physics, phase, t, dt)
            phi, phi_dot = shape.targets(phi, phi_dot, c.offset, u, u_dot)
        target, _ = schedule_target(
            phase, phi, phi_dot, start, t_ramp, gait.ramp_in, gait.ramp_out, windows
        )
        try:
            setpoint = physics.command(target)
        except DivergenceError as exc:
            diverged = str(exc)
            break
        rows["t"].append(physics.time)
        rows["phase"].append(phase)
        rows["sp"].append(setpoint)
        rows["q"].append(physics.joint_positions())
        rows["tau"].append(physics.joint_torques())
        rows["origin"].append(link_centre(physics.link_positions(), masses))
        rows["u"].append(u)
        rows["error"].append(steerer.error if steerer is not None else math.nan)
        if observer is not None:
            observer(physics)
    counts = physics.guard_counts
    n = robot.n_joints
    return Replay(
        time=np.array(rows["t"], dtype=np.float64),
        phase=np.array(rows["phase"], dtype=np.str_),
        setpoint=np.array(rows["sp"]).reshape(-1, n),
        position=np.array(rows["q"]).reshape(-1, n),
        torque=np.array(rows["tau"]).reshape(-1, n),
        chassis_origin=np.array(rows["origin"]).reshape(-1, 3),
        guard_clamps=counts.envelope + counts.rate_limit,
        diverged=diverged,
        steering=np.array(rows["u"], dtype=np.float64) if steering is not None else None,
        heading_error=np.array(rows["error"], dtype=np.float64) if steering is not None else None,
    )


def _planned_replay(
    physics: SnakePhysics,
    gait: GaitFile,
    robot: RobotDescription,
    duration: float,
    give_up: GiveUp | None = None,
) -> Replay:
    run = run_planned(physics, gait, robot, duration, give_up=give_up)
    masses = physics.link_masses()
    return Replay(
        time=run.time,
        phase=np.concatenate([["ARMED"], run.phase]).astype(np.str_),
        setpoint=np.concatenate([run.position[:1], run.setpoint]),
        position=run.position,
        torque=run.torque,
        # link_centre of every row, in one product: the same floats as row by row
        chassis_origin=(masses / masses.sum()) @ run.links,
        guard_clamps=run.guard_clamps,
        diverged=run.diverged,
        gave_up=run.gave_up,
    )


# A replay job of a population: (gait, duration or None for the file's, model variant or None).
ReplayJob = tuple[GaitFile, float | None, ModelVariant | None]


def _replay_job(robot: RobotDescription, job: ReplayJob, give_up: GiveUp | None = None) -> Replay:
    gait, duration, variant = job
    return replay_gait(gait, robot, duration=duration, variant=variant, give_up=give_up)


def replay_population(
    jobs: Sequence[ReplayJob],
    robot: RobotDescription,
    workers: int = 1,
    pool: Executor | None = None,
    give_up: GiveUp | None = None,
) -> list[Replay]:
    """The open-loop replay of every job, in order: in this process (``workers`` 1), on
    ``pool`` when given (``studio.sim.cluster.work_pool``: processes here or Ray; a search keeps
    one for all its generations, as a process start costs about a replay), or on a pool of
    ``workers`` processes made for the call.  The jobs go out in a few chunks per worker, or
    one at a time with ``give_up`` (``replay_gait``'s, for every job: a replay it stops costs
    less, and a worker that finishes early takes the next job)."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if pool is None and (workers == 1 or len(jobs) < 2):
        return [_replay_job(robot, job, give_up) for job in jobs]
    chunk = 1 if give_up is not None else max(1, math.ceil(len(jobs) / (2 * workers)))
    args = ([robot] * len(jobs), jobs, [give_up] * len(jobs))
    if pool is not None:
        return list(pool.map(_replay_job, *args, chunksize=chunk))
    with work_pool(min(workers, len(jobs))) as made:
        return list(made.map(_replay_job, *args, chunksize=chunk))
