"""MuJoCo physics of a snake robot, knowing nothing of tasks or rewards (dm_control's Physics).

The model is the shared MJCF text built from the robot description.  Set-points reach the
position actuators only through the robot's own guards (``onboard.guards``: position envelope,
then the set-point rate limit) at the robot's command rate (default 100 Hz, as the onboard
executor runs), so what the simulator does is what the robot would be allowed to do.

The executor's tracking-error fault is watched with its own guard every cycle
(:attr:`SnakePhysics.tracking_fault`): a motion the robot would refuse to follow is visible here.

Divergence (non-finite state, MuJoCo's bad-acceleration / instability warnings, or joint speeds
beyond :data:`DIVERGED_JOINT_SPEED`) raises :class:`DivergenceError`; callers end the
episode, they never reset silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np
import numpy.typing as npt

from onboard.guards import (
    Envelope,
    envelope_guard,
    rate_limit_ramp,
    setpoint_guards_track,
    tracking_error_run,
)
from shared.command_law import CommandLaw, velocity_setpoints
from shared.errors import SnakegaitError
from shared.mit import MitRanges, carried
from shared.mjcf import build_mjcf
from shared.robot import RobotDescription
from studio.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
DIVERGED_JOINT_SPEED = 100.0  # rad/s: far beyond anything the 5 rad/s set-point limit allows
_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADCTRL")
# Their indices in MjData.warning, in that order.
WARNING_IDS = np.array([int(getattr(mujoco.mjtWarning, w)) for w in _WARNINGS])


IntArray = npt.NDArray[np.int64]
Index = slice | IntArray  # rows of MuJoCo's arrays: a slice where contiguous (faster to read)


def _as_slice(index: IntArray) -> Index:
    """A contiguous index array as a slice: numpy reads a slice several times faster."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


class DivergenceError(SnakegaitError, RuntimeError):
    """The physics blew up; the state is meaningless from here on."""


CapsuleKind = Literal["overlap", "link"]


# The worlds a gait is judged in that its model does not know (the steering bars, the training
# evaluations' draws, the robustness variants' ends): µ and every link's mass scale, uniform.
FRICTION_SPAN = (0.8, 1.2)
MASS_SPAN = (0.9, 1.1)


@dataclass(frozen=True)
class ModelVariant:
    """A model a real robot may differ from the description by (``studio.gaits.robustness``).

    ``friction``: absolute µ on every geom, or None for the description's.  ``capsules``:
    "overlap" (the description's: each capsule's axis is one link long, so its caps reach a
    radius past both joints and neighbours overlap 2r there) or "link" (each capsule, caps
    included, exactly one link long: neighbours touch only at the joints).  ``mass_scale``
    multiplies every link's mass (inertia follows, the shape kept); ``kp_scale`` and
    ``kd_scale`` the position servos' gains.  The default is the description's model.

    Raises ValueError for an unknown capsule kind, a non-positive µ or scale.
    """

    name: str = "nominal"
    friction: float | None = None
    capsules: CapsuleKind = "overlap"
    mass_scale: float = 1.0
    kp_scale: float = 1.0
    kd_scale: float = 1.0

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigError("a model variant needs a name")
        if self.friction is not None and not (math.isfinite(self.friction) and self.friction > 0):
            raise ConfigError(
                f"variant {self.name!r}: friction must be positive, got {self.friction}"
            )
        if self.capsules not in ("overlap", "link"):
            raise ConfigError(
                f"variant {self.name!r}: capsules must be 'overlap' or 'link', "
                f"got {self.capsules!r}"
            )
        for label in ("mass_scale", "kp_scale", "kd_scale"):
            value = getattr(self, label)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"variant {self.name!r}: {label} must be positive, got {value}")


def _compile_model(robot: RobotDescription, variant: ModelVariant | None = None) -> mujoco.MjModel:
    """The MuJoCo model of ``robot`` (``shared.mjcf``, position servos), edited by ``variant``'s
    capsules, masses and gains through ``mujoco.MjSpec`` before compiling (µ is left to the
    caller: it is a field of the compiled model), with the recording sensors
    (:func:`_add_recording_sensors`), which read the state and never act on it."""
    spec = mujoco.MjSpec.from_string(build_mjcf(robot, "position"))
    _add_recording_sensors(spec, robot)
    if variant is None or (
        variant.capsules,
        variant.mass_scale,
        variant.kp_scale,
        variant.kd_scale,
    ) == ("overlap", 1.0, 1.0, 1.0):
        return spec.compile()
    length, radius = robot.links.length, robot.links.radius
    for k in range(robot.links.count):
        geom = spec.geom(f"link_{k:02d}_geom")
        if variant.capsules == "link":
            if not length > 2 * radius:
                raise ConfigError(
                    f"variant {variant.name!r}: links {length} m long cannot hold a capsule of "
                    f"radius {radius} m inside them"
                )
            geom.fromto = [radius, 0.0, 0.0, length - radius, 0.0, 0.0]
        geom.mass = geom.mass * variant.mass_scale  # the compiler derives the inertia
    for actuator in spec.actuators:
        # A position servo: force = gain·ctrl + bias₁·q + bias₂·q̇ = kp (ctrl − q) − kd q̇.
        actuator.gainprm[0] *= variant.kp_scale
        actuator.biasprm[1] *= variant.kp_scale
        actuator.biasprm[2] *= variant.kd_scale
    return spec.compile()


def _add_recording_sensors(spec: mujoco.MjSpec, robot: RobotDescription) -> None:
    """What a planned replay and a batch (``studio.sim.planned``, ``studio.sim.batch``) read
    each step without Python in the loop, as sensors: each link centre's position (``framepos``:
    the step's ``site_xpos``), then each joint's actuator force (``actuatorfrc``: its
    ``actuator_force``), in the description's order, then for each link whether it touches the
    ground (``contact`` with the ground, its ``found`` count: :meth:`SnakePhysics
    .links_in_contact` where positive).  Sensors are computed from the state in the step's
    forward pass; the dynamics do not see them."""
    for k in range(robot.links.count):
        spec.add_sensor(
            name=f"link_{k:02d}_centre_pos",
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"link_{k:02d}_centre",
        )
    for name in robot.joint_names:
        spec.add_sensor(
            name=f"{name}_force",
            type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
            objname=name,
        )
    found = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
    for k in range(robot.links.count):
        spec.add_sensor(
            name=f"link_{k:02d}_touch",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=f"link_{k:02d}_geom",
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname="ground",
            intprm=[found, 0, 1],  # the data "found", no reduction, one slot
        )


@dataclass
class GuardCounts:
    """How often the guards clamped a joint's set-point (joint-cycles)."""

    envelope: int = 0
    rate_limit: int = 0


@dataclass
class SnakePhysics:
    """One robot in MuJoCo, stepped in command cycles through the onboard guards."""

    robot: RobotDescription
    friction: float | None = None  # overrides the description's µ (domain randomisation)
    # s per MuJoCo step; None: the robot description's (the truth).  Training may take a
    # coarser one (studio.task.LineFollowConfig.physics_dt); nothing that certifies does.
    timestep: float | None = None
    # A perturbed model (studio.gaits.robustness); None: the description's.  Its µ, when it gives
    # one, is the µ (give it here or in ``friction``, not both).
    variant: ModelVariant | None = None
    # The gait's command law (``shared.command_law``): the v_des each cycle's frames carry,
    # as the bus carries it (quantised); "position": v_des = 0.
    command_law: CommandLaw = "position"
    model: mujoco.MjModel = field(init=False)
    data: mujoco.MjData = field(init=False)
    guard_counts: GuardCounts = field(init=False, default_factory=GuardCounts)
    # When a list, every command cycle's applied set-point (joint,) is appended to it.
    setpoint_trace: list[FloatArray] | None = field(init=False, default=None)
    # The executor's tracking-error fault, watched every command cycle with its own guard:
    # ``tracking_fault`` turns True (and stays so until reset) where the robot would FAULT.
    # None: the robot description's [safety] limits, as the executor uses them.
    tracking_limit: float | None = None  # rad
    tracking_cycles: int | None = None
    tracking_fault: bool = field(init=False, default=False)
    # Largest |set-point - measured| over the cycles of the last command / hold, rad.
    last_tracking_error: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        safety = self.robot.safety
        if self.tracking_limit is None:
            self.tracking_limit = safety.tracking_error_limit
        if self.tracking_cycles is None:
            self.tracking_cycles = safety.tracking_error_cycles
        self._tracking = (float(self.tracking_limit), int(self.tracking_cycles))
        friction = self.friction
        if self.variant is not None and self.variant.friction is not None:
            if friction is not None:
                raise ConfigError(
                    f"friction {friction} and variant {self.variant.name!r}'s "
                    f"{self.variant.friction}: give µ once"
                )
            friction = self.variant.friction
        self.model = _compile_model(self.robot, self.variant)
        self.data = mujoco.MjData(self.model)
        timestep = self.robot.physics.timestep if self.timestep is None else self.timestep
        if not timestep > 0:
            raise ConfigError(f"physics timestep must be positive, got {timestep}")
        self.model.opt.timestep = timestep
        # The robot's command rate, the one its executor runs at (``[control] command_rate_hz``).
        self.command_rate_hz = rate = self.robot.control.command_rate_hz
        substeps = round(1.0 / (rate * timestep))
        if substeps < 1 or abs(substeps * timestep * rate - 1.0) > 1e-9:
            raise ConfigError(
                f"command rate {rate} Hz is not a whole number of {timestep} s physics steps"
            )
        self.substeps_per_command = substeps
        self.command_dt = substeps * timestep
        self.envelope = Envelope.for_robot(self.robot)
        self.max_rate = self.robot.velocity_limits()
        m = self.model
        names = self.robot.joint_names
        joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        qpos_index = np.array([m.jnt_qposadr[j] for j in joint_ids], dtype=np.int64)
        qvel_index = np.array([m.jnt_dofadr[j] for j in joint_ids], dtype=np.int64)
        actuator_index = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names], dtype=np.int64
        )
        link_sites = np.array(
            [
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"link_{k:02d}_centre")
                for k in range(self.robot.links.count)
            ],
            dtype=np.int64,
        )
        self._link_bodies: IntArray = np.array(
            [
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link_{k:02d}")
                for k in range(self.robot.links.count)
            ]
        )
        self._link_geoms: IntArray = np.array(
            [
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"link_{k:02d}_geom")
                for k in range(self.robot.links.count)
            ]
        )
        self._link_masses: FloatArray = np.array(m.body_mass[self._link_bodies])
        self._link_site_ids = link_sites
        self._qpos_index = _as_slice(qpos_index)
        self._qvel_index = _as_slice(qvel_index)
        self._actuator_index = _as_slice(actuator_index)
        # ctrl = p + (kd / kp)·v_des turns the position servo's kp (ctrl − q) − kd q̇ into the
        # MIT law kp (p − q) + kd (v_des − q̇), with the model's own (variant's) gains.
        self._feedforward_gain: FloatArray = (
            -m.actuator_biasprm[actuator_index, 2] / m.actuator_gainprm[actuator_index, 0]
        )
        self._ranges = MitRanges.for_robot(self.robot)
        self._link_sites = _as_slice(link_sites)
        self._ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        # geom id -> link index (the link count: not a link's geom), for the contact test
        self._geom_link: IntArray = np.full(m.ngeom, self.robot.links.count, dtype=np.int64)
        self._geom_link[self._link_geoms] = np.arange(self.robot.links.count)
        if friction is not None:
            m.geom_friction[:, 0] = friction
        self.reset()

    # --- state -------------------------------------------------------------------------------

    def reset(self, yaw: float = 0.0) -> None:
        """Straight chain at rest on the ground along its heading ``yaw`` (rad about z)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        mujoco.mj_forward(m, d)
        self.setpoint = np.zeros(self.robot.n_joints)
        self.guard_counts = GuardCounts()
        self._tracking_streak = np.zeros(self.robot.n_joints, dtype=np.int64)
        self.tracking_fault = False
        self.last_tracking_error = 0.0

    @property
    def time(self) -> float:
        return float(self.data.time)

    def joint_positions(self) -> FloatArray:
        """Measured joint angles, rad, robot order."""
        return np.array(self.data.qpos[self._qpos_index])

    def joint_velocities(self) -> FloatArray:
        """Measured joint rates, rad/s, robot order."""
        return np.array(self.data.qvel[self._qvel_index])

    def joint_torques(self) -> FloatArray:
        """Actuator torques applied in the last step, N·m, robot order."""
        return np.array(self.data.actuator_force[self._actuator_index])

    def link_positions(self) -> FloatArray:
        """Centre of every link in the world, m, (link, 3): the virtual chassis's modules."""
        return np.array(self.data.site_xpos[self._link_sites])

    def link_axes(self) -> FloatArray:
        """Unit long axis (body x, the capsule's axis) of every link in the world, (link, 3)."""
        return np.array(self.data.xmat[self._link_bodies].reshape(-1, 3, 3)[:, :, 0])

    def link_attitudes(self) -> FloatArray:
        """World attitude of every link as a unit quaternion (w, x, y, z), (link, 4): what an
        IMU fixed to a link reports, before its errors."""
        return np.array(self.data.xquat[self._link_bodies])

    def link_velocities(self) -> tuple[FloatArray, FloatArray]:
        """Angular (rad/s) and linear velocity (m/s, of the link's centre) of every link in the
        world frame, each (link, 3); from the same forward pass as :meth:`link_positions`."""
        m, d = self.model, self.data
        velocity = np.empty((self.robot.links.count, 6))
        site = mujoco.mjtObj.mjOBJ_SITE
        for k, site_id in enumerate(self._link_site_ids):
            mujoco.mj_objectVelocity(m, d, site, int(site_id), velocity[k], 0)
        return velocity[:, :3], velocity[:, 3:]

    def link_masses(self) -> FloatArray:
        return self._link_masses

    def centre_of_mass(self) -> FloatArray:
        """Whole-robot centre of mass, m, (3,)."""
        return np.array(self.data.subtree_com[self._link_bodies[0]])

    def base_pose(self) -> FloatArray:
        """Head link pose: position (3) and quaternion w, x, y, z (4)."""
        return np.array(self.data.qpos[:7])

    def links_in_contact(self) -> npt.NDArray[np.bool_]:
        """Which links touch the ground now, (link,)."""
        pairs = self.data.contact.geom  # (contact, 2) geom ids
        # each contact's other geom where one is the ground, as a link (the last slot: none)
        links = self._geom_link[pairs[:, ::-1][pairs == self._ground]]
        touching = np.zeros(self.robot.links.count + 1, dtype=bool)
        touching[links] = True
        return touching[:-1]

    # --- stepping ----------------------------------------------------------------------------

    def command(self, desired: FloatArray) -> FloatArray:
        """Run one command cycle: guards on ``desired`` (rad), then the physics for one cycle.

        Returns the set-point that was applied.  Raises DivergenceError.
        """
        return self._guarded_cycles(np.asarray(desired, dtype=np.float64)[None])

    def hold(self, desired: FloatArray, cycles: int) -> FloatArray:
        """Run ``cycles`` command cycles towards one held target (a policy step).

        The same guards as :meth:`command` (envelope, then the rate limit every cycle), computed
        for all cycles at once.  Divergence is checked once, at the end: MuJoCo's warning
        counters keep, a blown-up state stays non-finite, and joint speeds are sampled at the
        policy rate.  Returns the last set-point.
        """
        inside = envelope_guard(desired, self.envelope)
        setpoints, rate_clamped = rate_limit_ramp(
            self.setpoint, inside.command, self.max_rate, self.command_dt, cycles
        )
        self.guard_counts.envelope += int(np.count_nonzero(inside.clamped)) * cycles
        self.guard_counts.rate_limit += rate_clamped
        return self.apply_setpoints(setpoints)

    def sweep(self, start: FloatArray, end: FloatArray, cycles: int) -> FloatArray:
        """Run ``cycles`` command cycles with the target moving linearly from ``start`` to ``end``.

        A first-order hold of a policy step: cycle k (1..cycles) aims at
        ``start + (end - start) k / cycles``, through the same guards as :meth:`command`.
        Returns the last set-point.
        """
        if cycles < 1:
            raise ValueError(f"cycles must be at least 1, got {cycles}")
        targets = start + (end - start) * (np.arange(1, cycles + 1)[:, None] / cycles)
        return self._guarded_cycles(targets)

    def _guarded_cycles(self, targets: FloatArray) -> FloatArray:
        """One command cycle per row of ``targets`` (cycle, joint), each through the guards."""
        # The guards depend only on the previous set-point, so the cycles' set-points come first.
        setpoints, enveloped, limited = setpoint_guards_track(
            self.setpoint, targets, self.envelope, self.max_rate, self.command_dt
        )
        self.guard_counts.envelope += enveloped
        self.guard_counts.rate_limit += limited
        return self.apply_setpoints(setpoints)

    def controls(self, setpoints: FloatArray, previous: FloatArray) -> FloatArray:
        """The actuators' ``ctrl`` for guarded set-points (cycle, joint) under the command law,
        ``previous`` the set-point of the cycle before the first: the set-points themselves on
        the position law; on the rate feed-forward, each shifted by (kd / kp)·v_des, v_des as
        the MIT frame carries it.  Every path that steps the physics (cycle by cycle, planned)
        takes its controls from here."""
        if self.command_law == "position":
            return setpoints
        rate = velocity_setpoints(self.command_law, previous, setpoints, self.command_dt)
        shifted: FloatArray = setpoints + self._feedforward_gain * carried(self._ranges, "v", rate)
        return shifted

    def apply_setpoints(self, setpoints: FloatArray) -> FloatArray:
        """Apply set-points that have been through the guards (cycle, joint), one command cycle
        each; tracking watched every cycle (from the angles sampled at each cycle's end),
        divergence once at the end.  Returns the last set-point.  Raises DivergenceError.

        The guards are the caller's (:meth:`command`, :meth:`hold`, :meth:`sweep`, or
        :mod:`studio.sim.batch` for many robots at once), and so are their clamp counts."""
        m, d, n = self.model, self.data, self.substeps_per_command
        ctrl, qpos, index, joints = d.ctrl, d.qpos, self._actuator_index, self._qpos_index
        measured = np.empty_like(setpoints)
        for k, control in enumerate(self.controls(setpoints, self.setpoint)):
            ctrl[index] = control
            mujoco.mj_step(m, d, nstep=n)
            measured[k] = qpos[joints]
        if self.setpoint_trace is not None:
            self.setpoint_trace.extend(setpoints)
        limit, needed = self._tracking
        self._tracking_streak, lost, worst = tracking_error_run(
            measured, setpoints, limit, self._tracking_streak, needed
        )
        if lost.any():
            self.tracking_fault = True
        self.last_tracking_error = worst
        last: FloatArray = setpoints[-1]
        self.setpoint = last
        self._check_divergence()
        return last

    def _check_divergence(self) -> None:
        d = self.data
        reason = divergence_reason(
            d.warning.number[WARNING_IDS] > 0, d.qpos, d.qvel, self._qvel_index, float(d.time)
        )
        if reason is not None:
            raise DivergenceError(reason)


def divergence_reason(
    warned: npt.NDArray[np.bool_], qpos: FloatArray, qvel: FloatArray, joints: Index, t: float
) -> str | None:
    """Why a robot's physics diverged, or None: a MuJoCo warning of :data:`WARNING_IDS`
    raised (``warned``, one flag each), a non-finite state, or a joint (``qvel[joints]``) faster
    than :data:`DIVERGED_JOINT_SPEED`, tested in that order; the message gives time ``t``.
    :class:`SnakePhysics` raises it, ``studio.sim.batch`` reports it per robot."""
    if warned.any():
        warning = mujoco.mjtWarning(int(WARNING_IDS[np.flatnonzero(warned)[0]]))
        return f"MuJoCo warning {warning.name} at t={t:.3f} s"
    if not (math.isfinite(qpos.sum()) and math.isfinite(qvel.sum())):
        return f"non-finite state at t={t:.3f} s"
    fastest = float(np.abs(qvel[joints]).max())
    if fastest > DIVERGED_JOINT_SPEED:
        return (
            f"a joint reached {fastest:.0f} rad/s at t={t:.3f} s (limit {DIVERGED_JOINT_SPEED:.0f})"
        )
    return None


def drawn_variant(
    rng: np.random.Generator, name: str, capsules: CapsuleKind = "overlap"
) -> ModelVariant:
    """A world drawn from :data:`FRICTION_SPAN` and :data:`MASS_SPAN` (µ first, then the mass
    scale, from ``rng``)."""
    friction = float(rng.uniform(*FRICTION_SPAN))
    mass = float(rng.uniform(*MASS_SPAN))
    return ModelVariant(name, friction=friction, mass_scale=mass, capsules=capsules)
