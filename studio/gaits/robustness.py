"""Gaits replayed under the model perturbations a real robot differs by.

A certified gait is certified on the description's model; the robot on the ground has another
friction, other masses, servos tuned a little differently, and a body whose modules are not the
overlapping capsules of ``shared.mjcf``.  :func:`replay_variants` replays one gait file through
``studio.sim.replay.replay_gait`` (the executor's schedule and guards) once per
:class:`~studio.sim.physics.ModelVariant` and reports what moved: distance along the heading line,
lateral divergence, the body's heading change, whether the run completed, and how much of the
motion was the smooth capsules rolling rather than the gait pushing (a gait that only works by
rolling its capsules will not work on a robot whose modules do not roll).

:data:`STANDARD_VARIANTS` are the perturbations a report checks; :func:`worst_case` picks the
variants that went least far and strayed most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from firmware_sim.imu import ImuErrors
from shared.chassis import chassis_heading
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.errors import StudioError
from studio.sim.physics import FRICTION_SPAN, MASS_SPAN, ModelVariant, SnakePhysics
from studio.sim.replay import DEFAULT_DURATION, SteeringRun, line_coordinates, replay_gait

FloatArray = npt.NDArray[np.float64]
_UP = np.array([0.0, 0.0, 1.0])

STANDARD_VARIANTS: tuple[ModelVariant, ...] = (
    ModelVariant("nominal"),
    ModelVariant(f"friction {FRICTION_SPAN[0]:g}", friction=FRICTION_SPAN[0]),
    ModelVariant(f"friction {FRICTION_SPAN[1]:g}", friction=FRICTION_SPAN[1]),
    ModelVariant("capsules one link long", capsules="link"),
    ModelVariant("mass -10%", mass_scale=MASS_SPAN[0]),
    ModelVariant("mass +10%", mass_scale=MASS_SPAN[1]),
    ModelVariant("PD gains -10%", kp_scale=0.9, kd_scale=0.9),
    ModelVariant("PD gains +10%", kp_scale=1.1, kd_scale=1.1),
)


@dataclass(frozen=True)
class VariantResult:
    """One gait replayed on one model variant.

    ``distance``: m along the heading line (``studio.sim.replay.line_coordinates``) at the end.
    ``lateral_max``: m, the largest |offset| from that line; ``lateral_final``: m, the offset at
    the end, positive to the left of the line.  ``heading_change``: rad, the body heading at the
    end minus at the start, wrapped to (−π, π] (see :func:`body_heading`).  ``rolling_share``:
    see :func:`rolling_share`, over the RUNNING cycles.  ``duration``: s replayed (ramps
    included; shorter than asked when the physics diverged).
    """

    variant: str
    distance: float
    lateral_max: float
    lateral_final: float
    heading_change: float
    rolling_share: float
    duration: float
    guard_clamps: int
    tracking_fault: bool
    diverged: str | None

    @property
    def completed(self) -> bool:
        """The replay ran to the end without divergence or the executor's tracking fault."""
        return self.diverged is None and not self.tracking_fault


@dataclass(frozen=True)
class WorstCase:
    """The variant that went least far, and the one that strayed furthest from the line."""

    least_distance: VariantResult
    most_lateral: VariantResult


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to (−π, π]."""
    wrapped = math.remainder(angle, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


def body_heading(points: FloatArray, masses: FloatArray | None = None) -> float:
    """Heading of a body with module positions ``points`` (module, 3), m: the yaw about world +z
    of its virtual chassis's long axis (:func:`shared.chassis.chassis_heading`, the function
    the robot computes its heading with).  Raises StudioError where that axis is vertical.
    """
    try:
        return chassis_heading(points, masses)
    except ValueError as exc:
        raise StudioError(str(exc)) from exc


def heading_change(start: FloatArray, end: FloatArray, masses: FloatArray | None = None) -> float:
    """:func:`body_heading` of ``end`` minus that of ``start`` (module, 3), wrapped to (−π, π]."""
    return wrap_angle(body_heading(end, masses) - body_heading(start, masses))


def rolling_share(
    axes: FloatArray, angular: FloatArray, linear: FloatArray, radius: float
) -> float:
    """The share of the links' horizontal motion that is their capsules rolling on the ground.

    Per link and sample: the spin about the link's own axis, ω_axial = ω · a (``axes`` a,
    ``angular`` ω in rad/s, world frame), rolls the capsule (``radius`` m) without slip at the
    ground velocity v_roll = r ω_axial (a × ẑ), horizontal and across the link.  Its component
    along the link centre's actual horizontal velocity v_h (from ``linear``, m/s) is the part of
    that motion rolling explains, clipped to [0, |v_h|]: spin against the motion explains none
    of it, spin faster than the motion explains no more than all of it.  The share is the sum of
    those parts over links and samples divided by the sum of |v_h|: 1 for pure rolling, 0 for
    sliding or pushing without spin, in [0, 1] always (0 where nothing moved).

    Arrays are (..., 3) of one shape, e.g. (time, link, 3).  Raises ValueError otherwise.
    """
    axes, angular, linear = (np.asarray(a, dtype=np.float64) for a in (axes, angular, linear))
    if not (axes.shape == angular.shape == linear.shape) or axes.shape[-1:] != (3,):
        raise StudioError(
            f"axes, angular and linear must be one (..., 3) shape, got "
            f"{axes.shape}, {angular.shape}, {linear.shape}"
        )
    spin = np.sum(angular * axes, axis=-1)  # rad/s about each link's axis
    roll = radius * spin[..., None] * np.cross(axes, _UP)  # m/s, ground speed rolling gives
    horizontal = linear * np.array([1.0, 1.0, 0.0])
    speed = np.linalg.norm(horizontal, axis=-1)
    along = np.sum(roll * horizontal, axis=-1) / np.where(speed > 0, speed, 1.0)
    total = float(speed.sum())
    if not total > 0:
        return 0.0
    return float(np.clip(along, 0.0, speed).sum() / total)


@dataclass
class _LinkRecorder:
    """An observer of ``replay_gait``: link poses and velocities once per replay row."""

    positions: list[FloatArray] = field(default_factory=list)
    axes: list[FloatArray] = field(default_factory=list)
    angular: list[FloatArray] = field(default_factory=list)
    linear: list[FloatArray] = field(default_factory=list)
    physics: SnakePhysics | None = None

    def __call__(self, physics: SnakePhysics) -> None:
        self.physics = physics
        self.positions.append(physics.link_positions())
        self.axes.append(physics.link_axes())
        angular, linear = physics.link_velocities()
        self.angular.append(angular)
        self.linear.append(linear)


def replay_variant(
    gait: GaitFile,
    robot: RobotDescription,
    variant: ModelVariant,
    duration: float = DEFAULT_DURATION,
    until: float | None = None,
) -> VariantResult:
    """Replay ``gait`` (``duration`` s of it, between the file's ramps) on ``robot`` with
    ``variant``'s model, measured over the whole replay or its first ``until`` s.  A gait with a
    steering block steers as the executor would (heading hold on its line, the heading through
    firmware_sim's IMU at its default errors, seed 0).  A divergence ends the replay and is
    reported, not raised.  Raises ValueError on ``until`` ≤ 0."""
    if until is not None and not until > 0:
        raise StudioError(f"until must be positive s, got {until}")
    recorder = _LinkRecorder()
    steering = None
    if gait.steering is not None and robot.imu is not None:
        steering = SteeringRun(imu=ImuErrors())
    replay = replay_gait(
        gait, robot, duration=duration, variant=variant, observer=recorder, steering=steering
    )
    if recorder.physics is None or len(recorder.positions) != replay.time.size:
        raise RuntimeError("the replay did not call its observer once per row")
    end = math.inf if until is None else until + 1e-9
    within = replay.time <= end
    last = int(np.flatnonzero(within)[-1])
    along, across = line_coordinates(replay.chassis_origin[within])
    masses = recorder.physics.link_masses()
    running = (replay.phase == "RUNNING") & within
    share = rolling_share(
        np.array(recorder.axes)[running],
        np.array(recorder.angular)[running],
        np.array(recorder.linear)[running],
        robot.links.radius,
    )
    return VariantResult(
        variant=variant.name,
        distance=float(along[-1]),
        lateral_max=float(np.abs(across).max()),
        lateral_final=float(across[-1]),
        heading_change=heading_change(recorder.positions[0], recorder.positions[last], masses),
        rolling_share=share,
        duration=float(replay.time[last]),
        guard_clamps=replay.guard_clamps,
        tracking_fault=recorder.physics.tracking_fault,
        diverged=replay.diverged,
    )


def replay_variants(
    gait: GaitFile,
    robot: RobotDescription,
    variants: Sequence[ModelVariant] = STANDARD_VARIANTS,
    duration: float = DEFAULT_DURATION,
) -> list[VariantResult]:
    """:func:`replay_variant` for every one of ``variants``, in order."""
    return [replay_variant(gait, robot, variant, duration) for variant in variants]


def worst_case(results: Sequence[VariantResult]) -> WorstCase:
    """The result with the smallest distance and the one with the largest lateral divergence
    (the first of equals).  Whether they completed is theirs to say.  Raises ValueError when
    ``results`` is empty."""
    if not results:
        raise ValueError("no results to take the worst of")
    return WorstCase(
        least_distance=min(results, key=lambda r: r.distance),
        most_lateral=max(results, key=lambda r: r.lateral_max),
    )


def format_results(results: Sequence[VariantResult]) -> str:
    """A plain-text table of ``results``, one row per variant (m, degrees, share)."""
    header = (
        f"{'variant':<24} {'distance m':>10} {'lat max m':>9} {'lat end m':>9} "
        f"{'heading °':>9} {'rolling':>7}  completed"
    )
    rows = [header]
    for r in results:
        status = "yes" if r.completed else (r.diverged or "tracking fault")
        rows.append(
            f"{r.variant:<24} {r.distance:>10.3f} {r.lateral_max:>9.3f} {r.lateral_final:>9.3f} "
            f"{math.degrees(r.heading_change):>9.1f} {r.rolling_share:>7.3f}  {status}"
        )
    return "\n".join(rows)
