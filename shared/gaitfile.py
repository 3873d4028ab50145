"""The gait file: a small, human-readable, versioned JSON formula that a robot can run open-loop.

Two forms, both paper notation (joint index n in robot-description order, t in seconds):

* ``fourier`` (paper eq. 8 plus an offset): φ_n(t) = β_n + Σ_k A_nk sin(2π f_nk t + δ_nk)
* ``serpentoid`` (paper eq. 9): φ_n(t) = A_n sin(ω_s n + ω_t t + δ_n) + β_n

A file names the robot description it was made for (name and content hash), carries a certificate
once certified (bounds proved per joint, the checks run with their margins, replay metrics) and
its provenance (policy / rollout hashes, code version, fit residuals).  Models are frozen and
strict; unknown fields, NaN/inf, negative amplitudes or frequencies and more than
:data:`MAX_COMPONENTS` sines per joint are refused with one message that names the field.

``python -m shared.gaitfile --write`` regenerates ``shared/gait.schema.json`` from these models.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Annotated, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from shared.command_law import CommandLaw
from shared.errors import GaitFileError, one_line
from shared.robot import RobotDescription, description_hash

GAIT_SCHEMA_VERSION = (
    2  # 2 adds the optional steering block and command law; version 1 files run as before
)
MAX_COMPONENTS = 256  # sines per joint: K beyond this is not a "small formula" any more
SCHEMA_PATH = Path(__file__).resolve().parent / "gait.schema.json"

_CONFIG = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

NonNegative = Annotated[float, Field(ge=0.0)]
Positive = Annotated[float, Field(gt=0.0)]
JointName = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,31}$")]
Sha256 = Annotated[str, Field(pattern=r"^sha256:[0-9a-f]{64}$")]
GaitId = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")]
# An angle within one turn either way.  Any phase has an equal one there, and a huge one is not
# harmless: sin(2πft + δ) with δ = 1e16 loses its fractional part to rounding, and the sampled
# set-points jump about at random although every bound (which assumes exact arithmetic) holds
# (found by benchmarks/fuzz_gait.py).
Angle = Annotated[float, Field(ge=-2 * math.pi, le=2 * math.pi)]


class FourierComponent(BaseModel):
    """One sine of a joint: A sin(2π f t + δ)."""

    model_config = _CONFIG

    amplitude: NonNegative  # rad
    frequency_hz: NonNegative  # Hz (0 is allowed: a constant A sin δ)
    phase: Angle  # rad


class FourierJoint(BaseModel):
    model_config = _CONFIG

    joint: JointName
    offset: float  # rad, β: the DC term
    components: Annotated[tuple[FourierComponent, ...], Field(max_length=MAX_COMPONENTS)]


class FourierForm(BaseModel):
    """Paper eq. 8 plus a DC term, one entry per joint in robot order."""

    model_config = _CONFIG

    kind: Literal["fourier"]
    joints: Annotated[tuple[FourierJoint, ...], Field(min_length=1)]


class SerpentoidJoint(BaseModel):
    model_config = _CONFIG

    joint: JointName
    amplitude: NonNegative  # rad, A_n
    offset: float  # rad, β_n
    phase: Angle  # rad, δ_n


class SerpentoidForm(BaseModel):
    """Paper eq. 9: a travelling wave with shared temporal and spatial frequencies."""

    model_config = _CONFIG

    kind: Literal["serpentoid"]
    omega_t: NonNegative  # rad/s, temporal frequency ω_t
    omega_s: Angle  # rad per joint index, spatial frequency ω_s
    joints: Annotated[tuple[SerpentoidJoint, ...], Field(min_length=1)]


GaitForm = Annotated[FourierForm | SerpentoidForm, Field(discriminator="kind")]


class RobotRef(BaseModel):
    """The exact robot description a gait was made and certified for."""

    model_config = _CONFIG

    name: JointName
    description_hash: Sha256


class JointBounds(BaseModel):
    """Proved bounds of one joint's trajectory over all time (from the coefficients)."""

    model_config = _CONFIG

    joint: JointName
    max_abs_position: NonNegative  # rad
    max_abs_velocity: NonNegative  # rad/s
    max_abs_acceleration: NonNegative  # rad/s²


class CheckResult(BaseModel):
    """One certification check: what was measured against which limit, with which margin."""

    model_config = _CONFIG

    name: Annotated[str, Field(min_length=1)]
    passed: bool
    value: float
    limit: float
    margin: NonNegative
    unit: str
    detail: str = ""


class ReplayMetrics(BaseModel):
    """Closed-loop replay of the gait in simulation, through the robot's own guards."""

    model_config = _CONFIG

    duration: Positive  # s simulated
    distance: float  # m covered along the heading line
    speed: float  # m/s, distance / duration
    lateral_divergence: NonNegative  # m, largest distance from the line
    peak_torque: NonNegative  # N·m
    max_tracking_error: NonNegative  # rad
    guard_clamps: Annotated[int, Field(ge=0)]


class Certificate(BaseModel):
    model_config = _CONFIG

    certified_at: Annotated[str, Field(min_length=1)]  # ISO 8601, UTC
    code_version: Annotated[str, Field(min_length=1)]
    bounds: Annotated[tuple[JointBounds, ...], Field(min_length=1)]
    checks: Annotated[tuple[CheckResult, ...], Field(min_length=1)]
    replay: ReplayMetrics


class JointResidual(BaseModel):
    model_config = _CONFIG

    joint: JointName
    rms: NonNegative  # rad, root-mean-square fit residual against the rollout


class Provenance(BaseModel):
    """Where the formula came from, so that any gait can be traced back to its policy."""

    model_config = _CONFIG

    created_at: Annotated[str, Field(min_length=1)]  # ISO 8601, UTC
    code_version: Annotated[str, Field(min_length=1)]
    policy_hash: Sha256 | None = None
    rollout_hash: Sha256 | None = None
    fit_residuals: tuple[JointResidual, ...] = ()
    note: str = ""


class TurnPoint(BaseModel):
    """One point of a steering calibration: the gait held at a constant u."""

    model_config = _CONFIG

    u: float  # steering input
    turn_rate: float  # rad/s of virtual chassis heading, counter-clockwise positive
    speed: float  # m/s of the chassis origin


class Steering(BaseModel):
    """Schema v2: the steering input u the executor may apply, and how it applies it.

    Each joint's offset moves by ``u·offset_taper`` (rad per unit u; on the bends, a biased
    gait that turns) and its swing about the offset is scaled by ``1 + u·taper_positive`` for
    u ≥ 0 and ``1 + u·taper_negative`` for u < 0 (``shared.steering``): one taper for both signs
    is a symmetric taper; a taper that only ever shrinks (gain ≤ 1) needs no rate headroom.
    ``shape`` names the family for the reader.  u obeys
    |u| ≤ u_max, |u̇| ≤ u_rate_max, |ü| ≤ u_accel_max, and the certificate's bounds hold for
    every such u(t).  The controller holds the chassis heading plus ``travel_angle`` on the
    reference, by default the gait's line: ``line_heading`` from the chassis heading measured
    at arming.
    """

    model_config = _CONFIG

    shape: Literal["bend_offset", "amplitude_taper", "mixed"]
    offset_taper: Annotated[tuple[float, ...], Field(min_length=1)]  # per joint, rad per unit u
    taper_positive: Annotated[tuple[float, ...], Field(min_length=1)]  # per joint
    taper_negative: Annotated[tuple[float, ...], Field(min_length=1)]  # per joint
    u_max: Annotated[float, Field(gt=0.0, le=1.0)]
    u_rate_max: Positive  # 1/s
    u_accel_max: Positive  # 1/s²
    kp: NonNegative  # u per rad of period-averaged heading error
    ki: NonNegative  # u per rad·s of integrated error
    period: Positive  # s the heading error is averaged over (the gait's period)
    # Command cycles between the controller's updates (the heading is computed on those): the
    # loop is slow by design, and the heading's forward kinematics is the cycle's dearest part.
    update_every: Annotated[int, Field(ge=1, le=1000)] = 20
    # Steer from the ramp-in on (the ramp-in turns a sidewinder: the searched EELS formula by
    # +9°), not only from RUNNING.  The ramp blends the steered gait in as it blends the gait.
    steer_in_ramp_in: bool = True
    # m: with a position source the reference turns toward the line by atan(cross-track /
    # lookahead), so the travel direction converges onto the line instead of only parallel.
    lookahead: Positive = 3.0
    # Without position fixes, hold the line itself, not only its heading: the cross-track is
    # dead-reckoned from the heading of travel at the calibration's speed for the current u
    # (needs a calibration), so the offset the robot gathers while it turns onto its line is
    # steered back.  False (and the default, as files written before it behave): heading only.
    dead_reckoning: bool = False
    # With position fixes, learn the travel angle from them (the fixes' direction of travel less
    # the chassis heading over the same gait periods, filtered), instead of holding the
    # calibration's: a world the model does not know moves it (one-link capsules: 3°).  False
    # (and the default, as files written before it behave): the calibration's, always.
    travel_from_fixes: bool = False
    # s: with position fixes (and dead reckoning), in RUNNING the position steered on is the
    # dead-reckoned one pulled toward each fix with this time constant, a complementary filter:
    # the fast motion from the heading (which the path answers late: its travel direction first
    # moves against a turn), the slow truth from the fixes.  0 (and the default, as files
    # written before it behave): each fix as it is.
    fix_time_constant: NonNegative = 0.0
    # m: where the ramp-in leaves the robot (its chassis origin at RUNNING less that at arming)
    # in the frame of the chassis heading at arming (x along it, y to its left), calibrated at
    # u = 0.  Dead reckoning starts from there with the line through the start, so the offset
    # the ramp-in gathers counts.  None (and files written before it): reckoning starts at
    # RUNNING, the line through the robot's place then.
    ramp_in_displacement: tuple[float, float] | None = None
    # rad: the heading error the controller sees when RUNNING begins, on the gait's own line
    # (reference − heading − travel angle; nominal model, exact heading), measured by ``steer``.
    # Of several starts of one motion (``snakegait-onboard run --start``: the gait and its
    # mirror image, whose ramp-in turns the body the other way) the executor runs the one
    # whose start_error plus the commanded heading is smallest (``onboard.steering
    # .choose_start``).  None (and files written before it): not measured, and such a file
    # runs only as the one start of its run.
    start_error: Angle | None = None
    travel_angle: Angle  # rad: direction of travel minus chassis heading
    line_heading: Angle  # rad: the gait's line minus the chassis heading at arming
    required: bool = False  # True: no heading, no run (safe stop) instead of open-loop
    calibration: tuple[TurnPoint, ...] = ()

    @model_validator(mode="after")
    def _gains_stay_positive(self) -> Self:
        for name in ("taper_positive", "taper_negative"):
            worst = max(abs(t) for t in getattr(self, name))
            if self.u_max * worst >= 1.0:
                raise ValueError(
                    f"{name}: u_max·|taper| reaches {self.u_max * worst:.3f}; it must stay "
                    "below 1 (a joint's swing would vanish or flip)"
                )
        if self.fix_time_constant > 0 and not (self.dead_reckoning and self.calibration):
            raise ValueError(
                "fix_time_constant needs dead_reckoning and a calibration: the fixes correct "
                "the position dead-reckoned at the calibration's speed"
            )
        if not len(self.taper_positive) == len(self.taper_negative) == len(self.offset_taper):
            raise ValueError("offset_taper, taper_positive and taper_negative differ in length")
        return self


class GaitFile(BaseModel):
    """A whole gait file (schema version 2; version 1 has no steering block)."""

    model_config = _CONFIG

    schema_version: Literal[1, 2]
    gait_id: GaitId
    robot: RobotRef
    form: GaitForm
    duration: Positive | Literal["periodic"]  # s, or run until stopped
    ramp_in: NonNegative  # s from the measured pose onto the gait
    ramp_out: NonNegative  # s from the gait to the zero pose
    certificate: Certificate | None = None
    provenance: Provenance
    steering: Steering | None = None  # schema 2 only; None: the gait runs open-loop
    # The v_des its command frames carry (``shared.command_law``); schema 2 only for any but
    # "position", the law of every version 1 file.
    command_law: CommandLaw = "position"

    @property
    def certified_span(self) -> float | None:
        """s of gait between the ramps that the certificate's closed-loop replay covered (its
        replay's duration less the ramps; the phases end on whole cycles, so this is at least
        the gait time the replay ran); None when uncertified.  The executor runs no longer."""
        if self.certificate is None:
            return None
        return self.certificate.replay.duration - self.ramp_in - self.ramp_out

    @model_validator(mode="after")
    def _joint_lists_agree(self) -> Self:
        names = self.joint_names
        if len(set(names)) != len(names):
            raise ValueError(f"form.joints: joint names repeat: {names}")
        if self.certificate is not None:
            bounded = tuple(b.joint for b in self.certificate.bounds)
            if bounded != names:
                raise ValueError("certificate.bounds: joints differ from form.joints")
        if self.steering is not None:
            if self.schema_version < 2:
                raise ValueError("steering: a steering block needs schema_version 2")
            if len(self.steering.taper_positive) != len(names):
                raise ValueError(
                    f"steering: {len(self.steering.taper_positive)} tapers for {len(names)} joints"
                )
        if self.command_law != "position" and self.schema_version < 2:
            raise ValueError(f"command_law: {self.command_law!r} needs schema_version 2")
        residuals = tuple(r.joint for r in self.provenance.fit_residuals)
        if residuals and residuals != names:
            raise ValueError("provenance.fit_residuals: joints differ from form.joints")
        return self

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.joint for j in self.form.joints)

    @property
    def n_components(self) -> int:
        """K: the most sines any joint uses (1 for a serpentoid)."""
        if isinstance(self.form, SerpentoidForm):
            return 1
        return max(len(j.components) for j in self.form.joints)


def lowest_schema_version(steering: Steering | None, command_law: CommandLaw) -> Literal[1, 2]:
    """The lowest schema version a gait with this steering block and command law can have:
    2 for a steering block or any law but the position law, else 1."""
    return 2 if steering is not None or command_law != "position" else 1


def parse_gait(text: str | bytes, source: str = "<gait>") -> GaitFile:
    """Parse gait JSON; raises GaitFileError with ``source: field.path: reason``."""
    try:
        return GaitFile.model_validate_json(text)
    except ValidationError as exc:
        raise GaitFileError(one_line(source, exc)) from exc


def load_gait(path: str | Path) -> GaitFile:
    """Read and validate a gait file; raises GaitFileError (unreadable or invalid)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise GaitFileError(f"{path}: cannot read gait file: {exc}") from exc
    return parse_gait(data, source=str(path))


def dump_gait(gait: GaitFile) -> str:
    """The canonical text of a gait file: indented JSON with a trailing newline.  A gait
    without steering has no ``steering`` key, and one on the position law no ``command_law``,
    so a version 1 file stays a version 1 file, byte for byte."""
    data = gait.model_dump(mode="json")
    if data.get("steering") is None:
        data.pop("steering", None)
    if data.get("command_law") == "position":
        data.pop("command_law", None)
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def save_gait(gait: GaitFile, path: str | Path) -> None:
    """Write atomically (temp file + rename) so a reader never sees half a gait."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(dump_gait(gait))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_gait_for_robot(gait: GaitFile, robot: RobotDescription) -> None:
    """Refuse a gait made for another robot, or another version of this robot's description.

    Raises GaitFileError naming the mismatch: robot name, description hash, joint count or order.
    """
    if gait.robot.name != robot.name:
        raise GaitFileError(f"robot.name: gait is for {gait.robot.name!r}, not {robot.name!r}")
    if len(gait.joint_names) != robot.n_joints:
        raise GaitFileError(
            f"form.joints: gait has {len(gait.joint_names)} joints, "
            f"robot {robot.name} has {robot.n_joints}"
        )
    if gait.joint_names != robot.joint_names:
        for index, (got, want) in enumerate(zip(gait.joint_names, robot.joint_names, strict=True)):
            if got != want:
                raise GaitFileError(
                    f"form.joints.{index}.joint: {got!r}, robot {robot.name} has {want!r} there"
                )
    expected = description_hash(robot)
    if gait.robot.description_hash != expected:
        raise GaitFileError(
            f"robot.description_hash: gait was made for {gait.robot.description_hash}, "
            f"this {robot.name} description is {expected}"
        )


def gait_json_schema() -> str:
    """The JSON Schema of :class:`GaitFile`, as committed in ``shared/gait.schema.json``."""
    schema = GaitFile.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = f"snakegait/gait/v{GAIT_SCHEMA_VERSION}"
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description="Print or write the gait-file JSON Schema.")
    parser.add_argument("--write", action="store_true", help=f"write {SCHEMA_PATH.name}")
    args = parser.parse_args()
    if args.write:
        SCHEMA_PATH.write_text(gait_json_schema(), encoding="utf-8")
        print(f"wrote {SCHEMA_PATH}")
    else:
        print(gait_json_schema(), end="")


if __name__ == "__main__":
    main()
