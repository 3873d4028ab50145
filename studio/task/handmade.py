"""Hand-made open-loop sidewinding gaits: the model's sanity checks and the baselines RL must beat.

* bend-bend chains (SEELS): the serpentoid sidewinder — pitch and yaw travelling waves, pitch
  amplitude 0.4 rad, yaw 0.8 rad, 2π/5 rad of phase per assembly, 0.5 Hz, yaw leading by π/2.  It
  is a paper eq. 9 serpentoid, so it is built as a real gait file and evaluated by the shared
  evaluator, like any gait the robot runs.
* bend-twist chains (EELS): the same waves emulated through universal joints — each assembly bends
  by hypot(pitch, yaw) in the direction θ_k = atan2(yaw, pitch), and twist k = θ_k − θ_{k−1}.  The
  first twist is held at 0: it would only spin the axially symmetric head capsule about its own
  axis, and following θ_0 would wind it up by a full turn every period.

:func:`run_open_loop` drives a robot with such set-points at the onboard command rate through the
onboard guards and reports what the sidewinding metrics need.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from onboard.schedule import RampWindows, smoothstep
from shared.chassis import virtual_chassis
from shared.gaiteval import coefficients, positions
from shared.gaitfile import GaitFile, Provenance, RobotRef, SerpentoidForm, SerpentoidJoint
from shared.robot import RobotDescription, description_hash
from studio.errors import StudioError
from studio.sim.physics import SnakePhysics

FloatArray = npt.NDArray[np.float64]
SetpointFn = Callable[[FloatArray], FloatArray]  # t (time,) -> set-points (time, joint)

PITCH_AMPLITUDE = 0.4  # rad
YAW_AMPLITUDE = 0.8  # rad
FREQUENCY_HZ = 0.5
PHASE_PER_ASSEMBLY = 2.0 * math.pi / 5.0  # rad
YAW_LEAD = math.pi / 2.0  # rad


@dataclass(frozen=True)
class SidewindingWave:
    pitch_amplitude: float = PITCH_AMPLITUDE
    yaw_amplitude: float = YAW_AMPLITUDE
    frequency_hz: float = FREQUENCY_HZ
    phase_per_assembly: float = PHASE_PER_ASSEMBLY
    yaw_lead: float = YAW_LEAD

    def pitch_yaw(self, t: FloatArray, assemblies: int) -> tuple[FloatArray, FloatArray]:
        """Pitch and yaw of every assembly, (time, assembly), rad."""
        phase = 2 * math.pi * self.frequency_hz * np.asarray(t)[:, None] + (
            self.phase_per_assembly * np.arange(assemblies)
        )
        return (
            self.pitch_amplitude * np.sin(phase),
            self.yaw_amplitude * np.sin(phase + self.yaw_lead),
        )


def _is_pitch(axis: tuple[float, float, float]) -> bool:
    return abs(axis[1]) > abs(axis[2])


def serpentoid_sidewinding_gait(
    robot: RobotDescription, wave: SidewindingWave | None = None, gait_id: str = "seels-handmade"
) -> GaitFile:
    """The serpentoid sidewinder of a bend-bend robot as a (uncertified) eq. 9 gait file.

    Eq. 9 indexes joints, not assemblies: with two joints per assembly the spatial frequency is
    half the phase per assembly, and a yaw joint's phase δ_n absorbs its extra half step.
    Raises ValueError for a robot with twist joints.
    """
    wave = wave or SidewindingWave()
    if any(j.kind == "twist" for j in robot.joints):
        raise StudioError(f"{robot.name} has twist joints: use universal_joint_sidewinding")
    per_assembly = robot.n_joints / (robot.links.count - 1)
    omega_s = wave.phase_per_assembly / per_assembly
    joints = []
    for n, joint in enumerate(robot.joints):
        lag = wave.phase_per_assembly * joint.assembly - omega_s * n
        if _is_pitch(joint.axis):
            joints.append(
                SerpentoidJoint(
                    joint=joint.name, amplitude=wave.pitch_amplitude, offset=0.0, phase=lag
                )
            )
        else:
            joints.append(
                SerpentoidJoint(
                    joint=joint.name,
                    amplitude=wave.yaw_amplitude,
                    offset=0.0,
                    phase=lag + wave.yaw_lead,
                )
            )
    return GaitFile(
        schema_version=1,
        gait_id=gait_id,
        robot=RobotRef(name=robot.name, description_hash=description_hash(robot)),
        form=SerpentoidForm(
            kind="serpentoid",
            omega_t=2 * math.pi * wave.frequency_hz,
            omega_s=omega_s,
            joints=tuple(joints),
        ),
        duration="periodic",
        ramp_in=2.0,
        ramp_out=2.0,
        provenance=Provenance(
            created_at="2026-12-13T00:00:00Z",
            code_version="studio.task.handmade",
            note="hand-made serpentoid sidewinder (pitch 0.4, yaw 0.8 rad, 0.5 Hz)",
        ),
    )


def serpentoid_sidewinding(
    robot: RobotDescription, wave: SidewindingWave | None = None
) -> SetpointFn:
    """Set-point function of the serpentoid sidewinder, through the shared gait evaluator."""
    c = coefficients(serpentoid_sidewinding_gait(robot, wave))
    return lambda t: np.atleast_2d(positions(c, np.asarray(t, dtype=np.float64)))


def universal_joint_sidewinding(
    robot: RobotDescription, wave: SidewindingWave | None = None
) -> SetpointFn:
    """Set-point function of a twist-then-bend chain emulating universal joints.

    Raises ValueError unless every assembly is exactly (twist, bend).
    """
    wave = wave or SidewindingWave()
    kinds = [j.kind for j in robot.joints]
    assemblies = robot.links.count - 1
    if kinds != ["twist", "bend"] * assemblies:
        raise StudioError(f"{robot.name} is not a twist-then-bend chain")

    def setpoints(t: FloatArray) -> FloatArray:
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        # Sample finely from 0 so that the unwrapped direction angles are continuous in time.
        dense = np.arange(0.0, float(times.max()) + 0.01, 0.01)
        pitch, yaw = wave.pitch_yaw(dense, assemblies)
        theta = np.unwrap(np.arctan2(yaw, pitch), axis=0)
        twist = np.diff(theta, axis=1, prepend=theta[:, :1])  # twist_0 = 0, see module docs
        twist -= 2 * math.pi * np.round(twist[:1] / (2 * math.pi))  # start within (-π, π]
        bend = np.hypot(pitch, yaw)
        out = np.empty((dense.size, robot.n_joints))
        out[:, 0::2], out[:, 1::2] = twist, bend
        return np.stack([np.interp(times, dense, out[:, j]) for j in range(robot.n_joints)], 1)

    return setpoints


@dataclass(frozen=True)
class OpenLoopRun:
    """What an open-loop run did (SI units); samples at the command rate."""

    time: FloatArray  # (time,) s
    centre_of_mass: FloatArray  # (time, 3) m
    chassis_axes: FloatArray  # (time, 3, 3)
    joint_positions: FloatArray  # (time, joint) rad, measured
    setpoints: FloatArray  # (time, joint) rad, after the guards
    guard_clamps: int


def run_open_loop(
    robot: RobotDescription,
    setpoints: SetpointFn,
    duration: float,
) -> OpenLoopRun:
    """Drive the robot with ``setpoints(t)`` for ``duration`` s through the onboard guards, at
    the robot's command rate."""
    physics = SnakePhysics(robot)
    times = np.arange(0.0, duration, physics.command_dt)
    targets = setpoints(times)
    com, axes, measured, applied = [], [], [], []
    frame = None
    for target in targets:
        applied.append(physics.command(target))
        frame = virtual_chassis(physics.link_positions(), physics.link_masses(), frame)
        com.append(physics.centre_of_mass())
        axes.append(frame.axes)
        measured.append(physics.joint_positions())
    counts = physics.guard_counts
    return OpenLoopRun(
        time=times + physics.command_dt,
        centre_of_mass=np.array(com),
        chassis_axes=np.array(axes),
        joint_positions=np.array(measured),
        setpoints=np.array(applied),
        guard_clamps=counts.envelope + counts.rate_limit,
    )


def open_loop_gait(robot: RobotDescription) -> SetpointFn:
    """The hand-made sidewinder of this robot's kind of chain."""
    if any(j.kind == "twist" for j in robot.joints):
        return universal_joint_sidewinding(robot)
    return serpentoid_sidewinding(robot)


def gait_setpoints(gait: GaitFile) -> SetpointFn:
    """Set-point function of a gait file's formula (the shared evaluator), ramps left out."""
    c = coefficients(gait)
    return lambda t: np.atleast_2d(positions(c, np.asarray(t, dtype=np.float64)))


def ramped_open_loop(
    robot: RobotDescription,
    t: FloatArray,
    ramp: float,
    offset: float = 0.0,
    gait: SetpointFn | None = None,
) -> FloatArray:
    """``gait`` (default: the hand-made one) at ``offset + t`` (rad, ``(time, joint)``), blended
    in from the resting pose over the first ``ramp`` s of ``t`` with the onboard ramp-in's
    staged schedule (``onboard.schedule``): no start-up jump."""
    times = np.asarray(t, dtype=np.float64)
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    blend = np.array([smoothstep(ti, ramp, windows.in_begin, windows.in_end)[0] for ti in times])
    setpoints = open_loop_gait(robot) if gait is None else gait
    return np.asarray(blend * setpoints(offset + times))
