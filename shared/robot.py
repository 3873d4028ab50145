"""Robot descriptions: the one place a chain's geometry, limits and actuators are written down.

A description is a TOML file (``shared/robots/eels.toml``, ``seels.toml`` ship); it loads into a
frozen, validated :class:`RobotDescription`.  Everything else (MJCF, certification, the onboard
guards, the CAN codec ranges, firmware_sim) reads joint counts, names, order and limits from here.
A description's content hash (:func:`description_hash`) is part of the gait-file contract: a gait
names the exact description it was certified for.

Chain convention: link 0 is the head, links are laid along their local +x axis; joint assembly
``k`` joins link ``k`` to link ``k + 1``; joints of one assembly act in file order (EELS: twist,
then bend).  All quantities are SI (metres, kilograms, seconds, radians, newton-metres).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Self

import numpy as np
import numpy.typing as npt
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from shared.errors import RobotDescriptionError, one_line

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
DESCRIPTION_SCHEMA_VERSION = 1
CHAIN_AXIS = (1.0, 0.0, 0.0)
MAX_NODE_ID = 0xFF  # an MIT reply names its node in one byte

FloatArray = npt.NDArray[np.float64]
_CONFIG = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Identifier = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,31}$")]


class Links(BaseModel):
    """Identical capsule links; the chain has ``count`` of them."""

    model_config = _CONFIG

    count: Annotated[int, Field(ge=2, le=256)]
    length: Positive  # metres, between the joint centres at either end
    radius: Positive  # metres, of the capsule
    mass: Positive  # kilograms, each


class Physics(BaseModel):
    """Simulation parameters measured to give stable, realistic sidewinding in MuJoCo."""

    model_config = _CONFIG

    timestep: Positive  # seconds
    integrator: Literal["Euler", "RK4", "implicit", "implicitfast"]
    friction: Positive  # isotropic Coulomb coefficient between links and ground
    joint_armature: NonNegative  # kg·m², reflected rotor inertia per joint
    joint_damping: NonNegative  # N·m·s/rad, passive viscous damping per joint
    gravity: tuple[float, float, float]  # m/s², world frame, z up


class Control(BaseModel):
    """The command law: the PD gains every joint runs at (studio actuators and firmware alike)
    and the rate the executor sends set-points at.

    The rate is part of the contract a certificate proves: the replay, the set-point rate
    limit per cycle and the tracking fault's ``tracking_error_cycles`` all mean what they say
    only at this rate, so the executor runs at it or refuses to run.
    """

    model_config = _CONFIG

    kp: NonNegative  # N·m/rad
    kd: NonNegative  # N·m·s/rad
    command_rate_hz: Positive  # Hz, set-points per second on every joint


class Safety(BaseModel):
    """The command law's limits: margins kept between a certified gait and the hard limits, and
    the tracking fault the executor takes and certification checks a gait stays clear of.

    They are part of the description, so its hash covers them: a certificate names the limits
    it was proved against, and a gait certified under other limits does not verify.
    """

    model_config = _CONFIG

    position_margin: NonNegative  # rad, inside every joint's position limits
    twist_margin: NonNegative  # rad, twist joints stay within ±(2π − twist_margin)
    tracking_error_limit: Positive  # rad between command and measurement, sustained: a FAULT
    tracking_error_cycles: Annotated[int, Field(ge=1)]  # command cycles it must last


class ActuatorModel(BaseModel):
    """An MIT-protocol actuator: the ranges its CAN fields map onto and its firmware behaviour."""

    model_config = _CONFIG

    p_min: float  # rad
    p_max: float
    v_min: float  # rad/s
    v_max: float
    kp_min: NonNegative  # N·m/rad
    kp_max: NonNegative
    kd_min: NonNegative  # N·m·s/rad
    kd_max: NonNegative
    t_min: float  # N·m, feed-forward torque field
    t_max: float
    i_min: float  # A, reply current field
    i_max: float
    torque_constant: Positive  # N·m/A at the output (gearing included)
    timeout_ms: Positive  # CAN watchdog: without a command for this long the node damps
    watchdog_kd: NonNegative  # N·m·s/rad, damping the watchdog falls back to

    @model_validator(mode="after")
    def _ranges_are_intervals(self) -> Self:
        for field in ("p", "v", "kp", "kd", "t", "i"):
            low, high = getattr(self, f"{field}_min"), getattr(self, f"{field}_max")
            if not low < high:
                raise ValueError(f"{field}_min ({low}) must be below {field}_max ({high})")
        return self


class Imu(BaseModel):
    """The robot's heading sensor: an IMU fixed to one link, on the bus (``shared.imu``).

    It reports that link's orientation in the world (its own fusion: yaw drifts with the gyro's
    bias, as a six-axis unit's does) and its angular rate; the onboard turns the orientation and
    the measured joint angles into the virtual chassis heading (``shared.chassis``).
    """

    model_config = _CONFIG

    link: Annotated[int, Field(ge=0)]  # the link it is fixed to, 0 = head, axes = the link's
    # Standard CAN ID of the orientation frame; the angular-rate frame is on can_id + 1.
    can_id: Annotated[int, Field(ge=1, le=0x7FE)]
    rate_hz: Positive  # Hz, samples per second (at least the command rate)
    max_angular_rate: Positive  # rad/s: a sample claiming more is garbage, never fed on
    # Cycles without an accepted sample before steering lets go (holds u, then ramps it to 0).
    stale_cycles: Annotated[int, Field(ge=1)]


class Pose(BaseModel):
    """A position source on the bus (a localization system's fixes, ``shared.pose``): where the
    virtual chassis origin is in the ground plane.  With it a steered gait follows its line by
    cross-track error, not only its heading."""

    model_config = _CONFIG

    can_id: Annotated[int, Field(ge=1, le=0x7FF)]  # standard ID of the position frame
    rate_hz: Positive  # Hz, fixes per second
    max_speed: Positive  # m/s: a fix implying a faster move than this (plus noise) is garbage
    # Command cycles without an accepted fix before line following falls back to heading hold.
    stale_cycles: Annotated[int, Field(ge=1)]


class Joint(BaseModel):
    """One actuated revolute joint, in chain order."""

    model_config = _CONFIG

    name: Identifier
    kind: Literal["bend", "twist"]
    assembly: Annotated[int, Field(ge=0)]  # joins link `assembly` to link `assembly + 1`
    axis: tuple[float, float, float]  # unit vector in the child link's frame at zero pose
    position_limit: tuple[float, float]  # rad, hard stops (lower, upper)
    velocity_limit: Positive  # rad/s, set-point rate limit the guards enforce
    torque_limit: Positive  # N·m, actuator saturation
    # Its actuator's standard CAN ID.  An MIT reply names its node in one byte, so 1..255
    # (an 11-bit ID above that could be commanded but its replies never matched).
    can_id: Annotated[int, Field(ge=1)]
    actuator: Identifier  # key into RobotDescription.actuators

    @field_validator("can_id")
    @classmethod
    def _one_byte_id(cls, value: int) -> int:
        if value > MAX_NODE_ID:
            raise ValueError(
                f"CAN ID {value} ({value:#x}) is over {MAX_NODE_ID}: an MIT actuator's reply "
                "carries its node ID in one byte"
            )
        return value

    @model_validator(mode="after")
    def _geometry(self) -> Self:
        norm = math.sqrt(sum(c * c for c in self.axis))
        if abs(norm - 1.0) > 1e-9:
            raise ValueError(f"joint {self.name}: axis {self.axis} must be a unit vector")
        along = abs(sum(a * c for a, c in zip(self.axis, CHAIN_AXIS, strict=True)))
        if self.kind == "twist" and abs(along - 1.0) > 1e-9:
            raise ValueError(f"joint {self.name}: a twist joint turns about the chain axis +x")
        if self.kind == "bend" and along > 1e-9:
            raise ValueError(f"joint {self.name}: a bend axis must be perpendicular to the chain")
        lower, upper = self.position_limit
        if not lower < 0.0 < upper:
            raise ValueError(
                f"joint {self.name}: position_limit {self.position_limit} must bracket 0"
            )
        return self


class RobotDescription(BaseModel):
    """A whole snake robot: links, joints in chain order, actuators, physics, control, safety."""

    model_config = _CONFIG

    schema_version: Literal[1]
    name: Identifier
    summary: str
    host_can_id: Annotated[int, Field(ge=0, le=0x7FF)]
    links: Links
    physics: Physics
    control: Control
    safety: Safety
    actuators: dict[Identifier, ActuatorModel]
    joints: tuple[Joint, ...]
    imu: Imu | None = None  # None: no heading sensor, every gait runs open-loop
    pose: Pose | None = None  # None: no position source, steering holds a heading only

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if not self.joints:
            raise ValueError("a robot needs at least one joint")
        names = [j.name for j in self.joints]
        if len(set(names)) != len(names):
            raise ValueError(
                f"joint names repeat: {sorted(n for n in names if names.count(n) > 1)}"
            )
        ids = [j.can_id for j in self.joints]
        if len(set(ids)) != len(ids):
            raise ValueError(f"CAN IDs repeat: {sorted({i for i in ids if ids.count(i) > 1})}")
        if self.host_can_id in ids:
            raise ValueError(f"host_can_id {self.host_can_id} is also a joint's CAN ID")
        assemblies = [j.assembly for j in self.joints]
        if assemblies != sorted(assemblies):
            raise ValueError("joints must be listed in chain order (assembly non-decreasing)")
        expected = list(range(self.links.count - 1))
        if sorted(set(assemblies)) != expected:
            raise ValueError(
                f"{self.links.count} links need joint assemblies 0..{self.links.count - 2}, "
                f"each with at least one joint; got {sorted(set(assemblies))}"
            )
        for joint in self.joints:
            self._check_joint_fits_actuator(joint)
        if self.imu is not None:
            self._check_imu(self.imu, set(ids))
        if self.pose is not None:
            taken = set(ids) | {self.host_can_id}
            if self.imu is not None:
                taken |= {self.imu.can_id, self.imu.can_id + 1}
            if self.pose.can_id in taken:
                raise ValueError(
                    f"pose.can_id {self.pose.can_id} is taken by a joint, the host or the IMU"
                )
        return self

    def _check_imu(self, imu: Imu, joint_ids: set[int]) -> None:
        if imu.link >= self.links.count:
            raise ValueError(f"imu.link {imu.link}: the chain has links 0..{self.links.count - 1}")
        for can_id in (imu.can_id, imu.can_id + 1):
            if can_id in joint_ids or can_id == self.host_can_id:
                raise ValueError(
                    f"imu.can_id {imu.can_id}: its frames use IDs {imu.can_id} and "
                    f"{imu.can_id + 1}, and {can_id} is taken by a joint or the host"
                )
        if imu.rate_hz < self.control.command_rate_hz:
            raise ValueError(
                f"imu.rate_hz {imu.rate_hz:g} is below the command rate "
                f"{self.control.command_rate_hz:g} Hz: steering reads a sample every cycle"
            )

    def _check_joint_fits_actuator(self, joint: Joint) -> None:
        model = self.actuators.get(joint.actuator)
        if model is None:
            raise ValueError(f"joint {joint.name}: unknown actuator {joint.actuator!r}")
        lower, upper = joint.position_limit
        checks = (
            ("position_limit", model.p_min <= lower and upper <= model.p_max, "P"),
            ("velocity_limit", joint.velocity_limit <= model.v_max, "V"),
            ("torque_limit", joint.torque_limit <= model.t_max, "T"),
            ("control.kp", model.kp_min <= self.control.kp <= model.kp_max, "KP"),
            ("control.kd", model.kd_min <= self.control.kd <= model.kd_max, "KD"),
        )
        for field, ok, mit_field in checks:
            if not ok:
                raise ValueError(
                    f"joint {joint.name}: {field} does not fit actuator {joint.actuator!r}'s "
                    f"MIT {mit_field} range"
                )

    # --- views used across the packages -------------------------------------------------------

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in chain order; raises KeyError naming the robot."""
        for index, joint in enumerate(self.joints):
            if joint.name == name:
                return index
        raise KeyError(f"robot {self.name} has no joint {name!r}")

    def position_limits(self) -> tuple[FloatArray, FloatArray]:
        """(lower, upper) hard stops per joint, rad, shape (joint,)."""
        limits = np.array([j.position_limit for j in self.joints], dtype=np.float64)
        return limits[:, 0], limits[:, 1]

    def safe_position_limits(self) -> tuple[FloatArray, FloatArray]:
        """(lower, upper) limits less the safety margins, rad: the certified envelope.

        Twist joints additionally stay within ±(2π − twist_margin), so windup past a full turn in
        either direction is impossible for a gait inside this envelope.
        """
        lower, upper = self.position_limits()
        margin = self.safety.position_margin
        lower, upper = lower + margin, upper - margin
        bound = self.twist_limits()
        return np.maximum(lower, -bound), np.minimum(upper, bound)

    def twist_mask(self) -> npt.NDArray[np.bool_]:
        """True for the twist joints, shape (joint,)."""
        return np.array([j.kind == "twist" for j in self.joints], dtype=np.bool_)

    def twist_bound(self) -> float:
        """|angle| a twist joint must stay within against windup, rad: 2π − ``twist_margin``
        (the one place it is computed)."""
        return 2.0 * math.pi - self.safety.twist_margin

    def twist_limits(self) -> FloatArray:
        """:meth:`twist_bound` on the twist joints, inf on the others, rad, shape (joint,)."""
        return np.where(self.twist_mask(), self.twist_bound(), np.inf)

    def velocity_limits(self) -> FloatArray:
        """Set-point rate limit per joint, rad/s, shape (joint,)."""
        return np.array([j.velocity_limit for j in self.joints], dtype=np.float64)

    def torque_limits(self) -> FloatArray:
        """Actuator torque saturation per joint, N·m, shape (joint,)."""
        return np.array([j.torque_limit for j in self.joints], dtype=np.float64)

    def can_ids(self) -> tuple[int, ...]:
        return tuple(j.can_id for j in self.joints)

    def actuator_of(self, joint: int | str) -> ActuatorModel:
        """The actuator model driving a joint, given by index or name."""
        index = joint if isinstance(joint, int) else self.joint_index(joint)
        return self.actuators[self.joints[index].actuator]


def canonical_json(description: RobotDescription) -> str:
    """The canonical form that is hashed: sorted keys, no whitespace, shortest round-trip floats.

    Comments, key order and number spelling in the TOML (``1`` vs ``1.0``) do not change it.
    """
    return json.dumps(
        description.model_dump(mode="json"),
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=False,
        ensure_ascii=False,
    )


def description_hash(description: RobotDescription) -> str:
    """``"sha256:<hex>"`` of :func:`canonical_json`: what a gait file pins its robot to."""
    digest = hashlib.sha256(canonical_json(description).encode("utf-8")).hexdigest()
    return f"sha256:{digest}"


def bundled_robots() -> tuple[str, ...]:
    """Names of the descriptions that ship in ``shared/robots``."""
    return tuple(sorted(p.stem for p in ROBOTS_DIR.glob("*.toml")))


def parse_robot(text: str, source: str = "<text>") -> RobotDescription:
    """Parse and validate description TOML text; raises RobotDescriptionError naming ``source``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotDescriptionError(f"{source}: not valid TOML: {exc}") from exc
    try:
        # Through JSON so that strict mode reads TOML arrays as tuples and integers as floats.
        return RobotDescription.model_validate_json(json.dumps(data, allow_nan=True))
    except ValidationError as exc:
        raise RobotDescriptionError(one_line(source, exc)) from exc


def load_robot(robot: str | Path) -> RobotDescription:
    """Load a robot by bundled name (``"eels"``, ``"seels"``) or by path to a TOML file.

    Raises RobotDescriptionError when the name is unknown, the file is missing or invalid.
    """
    text_robot = str(robot)
    if isinstance(robot, str) and "/" not in text_robot and not text_robot.endswith(".toml"):
        path = ROBOTS_DIR / f"{text_robot}.toml"
        if not path.exists():
            raise RobotDescriptionError(
                f"unknown robot {text_robot!r}: bundled robots are {', '.join(bundled_robots())}; "
                "or give a path to a .toml description"
            )
    else:
        path = Path(robot)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotDescriptionError(f"{path}: cannot read robot description: {exc}") from exc
    return parse_robot(text, source=str(path))


def describe(robot: RobotDescription) -> str:
    """A one-screen text table of a robot: what an operator checks before powering it."""
    lines = [
        f"{robot.name}: {robot.summary}",
        f"description hash {description_hash(robot)}",
        f"{robot.links.count} links x {robot.links.length} m, radius {robot.links.radius} m, "
        f"{robot.links.mass} kg; PD kp {robot.control.kp} N·m/rad, kd {robot.control.kd} N·m·s/rad",
        f"{'joint':<10} {'kind':<6} {'asm':>3} {'axis':<12} {'limits rad':<18} "
        f"{'rate rad/s':>10} {'torque N·m':>10} {'CAN':>4}",
    ]
    for j in robot.joints:
        axis = "[" + ",".join(f"{c:g}" for c in j.axis) + "]"
        limits = f"[{j.position_limit[0]:+.3f}, {j.position_limit[1]:+.3f}]"
        lines.append(
            f"{j.name:<10} {j.kind:<6} {j.assembly:>3} {axis:<12} {limits:<18} "
            f"{j.velocity_limit:>10.2f} {j.torque_limit:>10.1f} {j.can_id:>4}"
        )
    return "\n".join(lines)
