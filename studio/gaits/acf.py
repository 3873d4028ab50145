"""Annealed Chain Fitting (Hatton & Choset 2010): the classical baseline of the paper's fig. 5.

ACF *sculpts* the chain onto a backbone curve at discrete keyframes of one gait cycle, then
*keyframe wave extraction* interpolates the keyframes into the joint waves sent to the robot.

* **Backbone** (:func:`sidewinding_backbone`): sidewinding as two orthogonal curvature waves
  along arc length s, travelling in time: κ_v = A_v sin(2π(f t + s/λ)) about the body y axis
  (pitch) and κ_h = A_h sin(2π(f t + s/λ) + π/2) about z (yaw), integrated through a
  twist-free (Bishop) frame from the identity at s = 0.  The shape is the hand-made gait's
  (``studio.task.handmade``): its per-assembly pitch and yaw divided by the link length.
* **Fit** (:func:`fit_chain`): the head sits at the curve's start, its link along the chord to
  the curve; then a sliding window of ``window`` assemblies moves from head to tail, each step
  one link further, minimising (L-BFGS-B, joint position limits as bounds, twists inside their
  ±2π stops) the squared distances of the joint points it moves to the curve; a last pass
  polishes the whole chain.  Each keyframe starts from the previous one's angles.
* **Failure modes**, as the paper reports for bend-twist chains: the head is pinned to the
  curve's frame, so the first twist must turn once per cycle — it *winds up* until its stop
  (:func:`studio.task.metrics.windup_events`); and the warm-started solver may hop to another
  assembly mode (twist + π, bend negated), a step no actuator can follow
  (:func:`studio.task.metrics.jump_events`).

:func:`acf_gait` fits the interpolated waves with the project's harmonic Fourier machinery
(``studio.gaits.fit``, ``studio.gaits.periodic``, ``studio.gaits.limits``), so ACF is
certified and replayed like any other gait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.gaitfile import GaitFile, dump_gait, parse_gait
from shared.kinematics import chain_points
from shared.robot import RobotDescription
from studio.errors import FitError
from studio.extras import require
from studio.gaits.fit import Fit, fit_fourier
from studio.gaits.limits import Projection, project
from studio.gaits.periodic import ProjectedFit, commensurate, finish_fit
from studio.gaits.pipeline import DEFAULT_K, gait_from_fit
from studio.task.handmade import SidewindingWave
from studio.task.metrics import Detection, joint_trajectory, jump_events, windup_events

FloatArray = npt.NDArray[np.float64]
TWO_PI = 2.0 * math.pi
GRADIENT_STEP = 1e-6  # rad, central differences of the fit's cost
BAND_LINKS = 1.5  # links of arc either side of a point's start that its distance looks at
CURVE_MARGIN = 1.2  # the backbone is this many chain lengths long, so the tail stays on it


@dataclass(frozen=True)
class BackboneWave:
    """The two curvature waves of the sidewinding backbone.  Defaults: the hand-made gait
    (pitch 0.4 rad, yaw 0.8 rad per assembly, 5 assemblies per wave, 0.5 Hz) on 0.4 m links."""

    vertical_curvature: float = 1.0  # 1/m, amplitude of the pitch wave (bending about body y)
    horizontal_curvature: float = 2.0  # 1/m, amplitude of the yaw wave (bending about body z)
    wavelength: float = 2.0  # m of arc length per spatial period
    frequency_hz: float = 0.5
    lead: float = math.pi / 2.0  # rad the horizontal wave leads the vertical one

    def __post_init__(self) -> None:
        values = (self.vertical_curvature, self.horizontal_curvature, self.lead)
        if not all(math.isfinite(v) for v in values):
            raise FitError(f"backbone wave values must be finite, got {self}")
        if min(self.vertical_curvature, self.horizontal_curvature) < 0.0:
            raise FitError(f"curvature amplitudes are 1/m ≥ 0, got {self}")
        if not (self.wavelength > 0.0 and math.isfinite(self.wavelength)):
            raise FitError(f"wavelength must be a positive length in m, got {self.wavelength}")
        if not (self.frequency_hz > 0.0 and math.isfinite(self.frequency_hz)):
            raise FitError(f"frequency must be positive Hz, got {self.frequency_hz}")

    @classmethod
    def for_robot(
        cls, robot: RobotDescription, wave: SidewindingWave | None = None
    ) -> BackboneWave:
        """The backbone of the hand-made ``wave`` on this robot's links: curvature = angle per
        assembly / link length, wavelength = link length × assemblies per spatial period."""
        wave = wave or SidewindingWave()
        length = robot.links.length
        return cls(
            vertical_curvature=wave.pitch_amplitude / length,
            horizontal_curvature=wave.yaw_amplitude / length,
            wavelength=TWO_PI * length / wave.phase_per_assembly,
            frequency_hz=wave.frequency_hz,
            lead=wave.yaw_lead,
        )

    @property
    def period(self) -> float:
        """s of one gait cycle."""
        return 1.0 / self.frequency_hz

    def curvature(self, s: FloatArray, time: float) -> tuple[FloatArray, FloatArray]:
        """(vertical, horizontal) curvature, 1/m, at arc lengths ``s`` (m) and ``time`` (s)."""
        phase = TWO_PI * (
            self.frequency_hz * time + np.asarray(s, dtype=np.float64) / self.wavelength
        )
        return (
            self.vertical_curvature * np.sin(phase),
            self.horizontal_curvature * np.sin(phase + self.lead),
        )


def _rotations(vectors: FloatArray) -> FloatArray:
    """Rodrigues: rotation matrices (n, 3, 3) of rotation vectors (n, 3), rad."""
    angle = np.linalg.norm(vectors, axis=1)
    axis = vectors / np.where(angle > 0.0, angle, 1.0)[:, None]
    x, y, z = axis.T
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    result: FloatArray = np.eye(3) + s * k + (1.0 - c) * (k @ k)
    return result


def sidewinding_backbone(
    wave: BackboneWave | None = None, time: float = 0.0, *, length: float = 5.0, samples: int = 501
) -> FloatArray:
    """The backbone at ``time`` (s) as points (samples, 3), m, evenly spaced over ``length`` m of
    arc: its start at the origin with the body frame (tangent +x), the frame carried along by
    the curvature waves without twist (held constant over each step).  Raises ValueError on a
    non-positive length or fewer than 2 samples."""
    wave = wave or BackboneWave()
    if not (length > 0.0 and math.isfinite(length)) or samples < 2:
        raise FitError(f"need length > 0 m and samples ≥ 2, got {length} and {samples}")
    ds = length / (samples - 1)
    middle = (np.arange(samples - 1, dtype=np.float64) + 0.5) * ds
    vertical, horizontal = wave.curvature(middle, time)
    omega = np.stack([np.zeros_like(vertical), vertical, horizontal], axis=1) * ds
    steps, halves = _rotations(omega), _rotations(0.5 * omega)
    # Curvature held over a step bends it into an arc: its chord leaves along the half-way
    # tangent, sin(θ/2) / (θ/2) of the arc long.
    chords = ds * np.sinc(np.linalg.norm(omega, axis=1) / TWO_PI)
    frame, point = np.eye(3), np.zeros(3)
    points = [point]
    for step, half, chord in zip(steps, halves, chords, strict=True):
        point = point + chord * (frame @ half)[:, 0]
        frame = frame @ step
        points.append(point)
    return np.array(points)


@dataclass(frozen=True)
class ChainFit:
    """The chain fitted to a backbone at one keyframe."""

    angles: FloatArray  # (joint,) rad, robot order
    residual: float  # m, RMS distance of the joint points to the curve
    distances: FloatArray  # (links + 1,) m, each joint point's distance to the curve


def _segment_distances(points: FloatArray, start: FloatArray, step: FloatArray) -> FloatArray:
    """Squared distances of points (..., P, 3) to polyline segments from ``start`` along
    ``step`` ((S, 3) for every point, or (P, S, 3) per point), m², shape (..., P, S)."""
    length2 = np.maximum(np.einsum("...j,...j->...", step, step), 1e-300)
    relative = points[..., None, :] - start
    u = np.clip(np.einsum("...j,...j->...", relative, step) / length2, 0.0, 1.0)
    offset = relative - u[..., None] * step
    result: FloatArray = np.einsum("...j,...j->...", offset, offset)
    return result


def _base_pose(curve: FloatArray, link_length: float) -> FloatArray:
    """Head pose (7,) at the curve's start, its link along the chord to the curve point one link
    away (the smallest rotation from +x; the curve's start frame is the body frame)."""
    reach = np.linalg.norm(curve - curve[0], axis=1)
    beyond = np.flatnonzero(reach >= link_length)
    if beyond.size == 0:
        raise FitError(f"the curve never gets one link ({link_length} m) from its start")
    i = int(beyond[0])
    a, d = curve[i - 1] - curve[0], curve[i] - curve[i - 1]
    # |a + u d| = L on the segment that crosses the sphere of radius L about the start.
    qa, qb, qc = d @ d, 2.0 * (a @ d), a @ a - link_length**2
    u = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
    direction = (a + u * d) / link_length
    axis = np.cross([1.0, 0.0, 0.0], direction)
    sine, cosine = float(np.linalg.norm(axis)), float(direction[0])
    angle = math.atan2(sine, cosine)
    axis = axis / sine if sine > 1e-12 else np.array([0.0, 0.0, 1.0])
    quaternion = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
    return np.concatenate([curve[0], quaternion])


def fit_chain(
    robot: RobotDescription,
    curve: FloatArray,
    initial: FloatArray | None = None,
    *,
    window: int = 3,
    polish: bool = True,
    max_iterations: int = 200,
) -> ChainFit:
    """Annealed chain fitting at one keyframe: the joint angles (rad) that put the chain's joint
    points (``shared.kinematics.chain_points``) on ``curve`` (points (n, 3), m, the polyline
    through them; its start is the head, its start frame the body frame).

    ``initial`` (joint,) rad warm-starts the fit (default: straight); ``window`` assemblies are
    optimised at a time while the window slides one link at a time from head to tail, then
    ``polish`` re-fits all joints at once.  Raises ValueError on malformed arrays or a curve
    shorter than one link."""
    optimize = require("scipy.optimize")
    curve = np.asarray(curve, dtype=np.float64)
    if curve.ndim != 2 or curve.shape[1] != 3 or curve.shape[0] < 2:
        raise ValueError(f"curve must be points (n ≥ 2, 3), got shape {curve.shape}")
    if window < 1:
        raise FitError(f"window is at least one assembly, got {window}")
    lower, upper = robot.position_limits()
    start = np.zeros(robot.n_joints) if initial is None else np.asarray(initial, dtype=np.float64)
    if (
        start.shape != (robot.n_joints,)
        or not np.all(np.isfinite(curve))
        or not np.all(np.isfinite(start))
    ):
        raise FitError(f"need finite curve and initial angles ({robot.n_joints},) for {robot.name}")
    angles = np.clip(start, lower, upper)
    base = _base_pose(curve, robot.links.length)
    assemblies = [
        np.flatnonzero([j.assembly == a for j in robot.joints])
        for a in range(robot.links.count - 1)
    ]
    start_points, steps = curve[:-1], np.diff(curve, axis=0)
    # Each point is measured against the stretch of curve within BAND_LINKS links of arc of
    # where it starts: a local projection, cheaper than the whole curve and never latching
    # onto a far part of it.
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(steps, axis=1))])
    band = max(1, math.ceil(BAND_LINKS * robot.links.length * steps.shape[0] / arc[-1]))
    offsets = np.arange(-band, band + 1)

    def solve(free: npt.NDArray[np.intp], first: int, last: int) -> None:
        """Re-fit joints ``free`` to the points first..last (inclusive), in place."""
        n = free.size
        deltas = np.concatenate([np.zeros((1, n)), np.eye(n), -np.eye(n)]) * GRADIENT_STEP
        rows = np.tile(angles, (2 * n + 1, 1))
        pose = np.tile(base, (2 * n + 1, 1))
        now = chain_points(robot, angles[None, :], base[None, :])[0, first : last + 1]
        nearest = _segment_distances(now, start_points, steps).argmin(axis=-1)
        local = np.clip(nearest[:, None] + offsets, 0, steps.shape[0] - 1)
        local_start, local_step = start_points[local], steps[local]

        def cost(x: FloatArray) -> tuple[float, FloatArray]:
            rows[:, free] = x + deltas
            points = chain_points(robot, rows, pose)[:, first : last + 1]
            total = _segment_distances(points, local_start, local_step).min(axis=-1).sum(axis=1)
            return float(total[0]), (total[1 : n + 1] - total[n + 1 :]) / (2 * GRADIENT_STEP)

        result = optimize.minimize(
            cost,
            angles[free],
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lower[free], upper[free], strict=True)),
            options={"maxiter": max_iterations, "ftol": 1e-15, "gtol": 1e-10},
        )
        angles[free] = np.clip(result.x, lower[free], upper[free])

    for a in range(len(assemblies)):
        low = max(0, a - window + 1)
        solve(np.concatenate(assemblies[low : a + 1]), low + 2, a + 2)
    if polish:
        solve(np.arange(robot.n_joints), 2, robot.links.count)
    points = chain_points(robot, angles[None, :], base[None, :])[0]
    distances = np.sqrt(_segment_distances(points, start_points, steps).min(axis=-1))
    return ChainFit(angles.copy(), float(np.sqrt(np.mean(distances**2))), distances)


@dataclass(frozen=True)
class ACFResult:
    """An ACF run: keyframes over whole cycles and the waves interpolated from them."""

    keyframe_t: FloatArray  # (K·C + 1,) s, K a cycle over C cycles; the last is the first's curve
    keyframe_q: FloatArray  # (K·C + 1, joint) rad, as fitted, each warm-started from the last
    residuals: FloatArray  # (K·C + 1,) m, RMS distance of the joint points to the backbone
    keyframes_per_cycle: int  # K
    winding: FloatArray  # (joint,) rad the waves advance per keyframe span (whole turns, twists)
    t: FloatArray  # (time,) s, at 100 Hz over the requested cycles
    q: FloatArray  # (time, joint) rad, the keyframe waves clamped at the hard stops
    frequency_hz: float  # of the gait cycle
    joint_names: tuple[str, ...]  # the robot's, in order
    windup: Detection  # of (t, q)
    jumps: Detection  # of the keyframes


def keyframe_waves(
    keyframe_t: FloatArray,
    keyframe_q: FloatArray,
    robot: RobotDescription,
    t: FloatArray,
    interpolation: Literal["cubic", "linear"] = "cubic",
) -> tuple[FloatArray, FloatArray]:
    """Keyframe wave extraction: (q (time, joint) rad at ``t`` s, winding (joint,) rad/span).

    The keyframes span whole gait cycles (the last on the first one's curve).  Twist joints
    may end it a whole number of turns on (``winding``, which the waves carry on from span to
    span); the rest repeats, a periodic spline (or linear interpolation) through all keyframes
    but the last, closing onto the first one span later.  The waves are clamped at the hard
    stops, as the robot's joints would be.  Raises ValueError on malformed input."""
    keyframe_t, keyframe_q = joint_trajectory(keyframe_t, keyframe_q, robot)
    if keyframe_t.size < 3:
        raise FitError(f"need at least 3 keyframes, got {keyframe_t.size}")
    period = float(keyframe_t[-1] - keyframe_t[0])
    twist = robot.twist_mask()
    turns = np.round((keyframe_q[-1] - keyframe_q[0]) / TWO_PI)
    winding = np.where(twist, TWO_PI * turns, 0.0)
    phase = keyframe_t - keyframe_t[0]
    periodic = keyframe_q - winding * (phase / period)[:, None]
    periodic[-1] = periodic[0]
    since = np.asarray(t, dtype=np.float64) - keyframe_t[0]
    local = np.mod(since, period)
    if interpolation == "cubic":
        spline = require("scipy.interpolate").CubicSpline(phase, periodic, bc_type="periodic")
        wave = spline(local)
    elif interpolation == "linear":
        wave = np.stack([np.interp(local, phase, periodic[:, j]) for j in range(robot.n_joints)], 1)
    else:
        raise FitError(f"interpolation is cubic or linear, got {interpolation!r}")
    lower, upper = robot.position_limits()
    q = np.clip(wave + winding * (since / period)[:, None], lower, upper)
    return q, winding


def annealed_chain_fitting(
    robot: RobotDescription,
    keyframes: int = 16,
    *,
    wave: BackboneWave | None = None,
    cycles: float = 3.0,
    keyframe_cycles: int = 1,
    window: int = 3,
    interpolation: Literal["cubic", "linear"] = "cubic",
    windup_tolerance: float = 0.01,
) -> ACFResult:
    """ACF of ``wave`` (default: the hand-made gait's on this robot's links): ``keyframes``
    fits per gait cycle over ``keyframe_cycles`` cycles plus one closing the last, each
    warm-started from the one before; then the keyframe waves (:func:`keyframe_waves`) over
    ``cycles`` cycles at 100 Hz and their windup (``windup_tolerance`` rad) and jump events.

    One keyframe cycle is the method as published; more let the warm start run into the
    twist stops, where the fit fails or hops to another assembly mode.  Raises ValueError on
    fewer than 2 keyframes, or a non-positive cycle count."""
    wave = wave or BackboneWave.for_robot(robot)
    if keyframes < 2 or not cycles > 0.0 or keyframe_cycles < 1:
        raise FitError(
            f"need keyframes ≥ 2 and cycles, keyframe cycles > 0; got {keyframes}, {cycles} "
            f"and {keyframe_cycles}"
        )
    length = CURVE_MARGIN * robot.links.count * robot.links.length
    samples = max(2, math.ceil(length / 0.01)) + 1  # 1 cm of arc between curve points
    count = keyframes * keyframe_cycles + 1
    times = np.arange(count, dtype=np.float64) * (wave.period / keyframes)
    angles, residuals = [], []
    previous = None
    for time in times:
        curve = sidewinding_backbone(wave, float(time), length=length, samples=samples)
        fit = fit_chain(robot, curve, previous, window=window)
        previous = fit.angles
        angles.append(fit.angles)
        residuals.append(fit.residual)
    keyframe_q = np.array(angles)
    rate = robot.control.command_rate_hz
    t = np.arange(round(cycles * wave.period * rate)) / rate
    q, winding = keyframe_waves(times, keyframe_q, robot, t, interpolation)
    return ACFResult(
        keyframe_t=times,
        keyframe_q=keyframe_q,
        residuals=np.array(residuals),
        keyframes_per_cycle=keyframes,
        winding=winding,
        t=t,
        q=q,
        frequency_hz=wave.frequency_hz,
        joint_names=robot.joint_names,
        windup=windup_events(t, q, robot, windup_tolerance),
        jumps=jump_events(times, keyframe_q, robot),
    )


def acf_gait(
    robot: RobotDescription,
    result: ACFResult,
    *,
    k: int = DEFAULT_K,
    gait_id: str | None = None,
    projection: Projection = "scale",
) -> GaitFile:
    """The ACF waves as an uncertified, periodic gait file: ``k`` harmonics of the keyframe
    cycle frequency per joint (``studio.gaits.fit.fit_fourier``), on an exact period
    (``studio.gaits.periodic.commensurate``), made to fit the limits
    (``studio.gaits.limits.project``)
    and written by ``studio.gaits.pipeline.gait_from_fit`` — the same path as a distilled rollout,
    so :func:`studio.gaits.certify.certify` judges it like any other gait.  Raises ValueError on a
    result of another robot or a K outside 1..256."""
    if result.joint_names != robot.joint_names:
        raise FitError(f"the ACF result's joints {result.joint_names} are not {robot.name}'s")
    t, q = result.t, result.q
    f0 = result.frequency_hz
    # The harmonic fit polishes f0 (by up to 2 %); the keyframe cycle is exact, so the
    # frequencies go back onto its harmonics before the projection.
    fit = commensurate(fit_fourier(t, q, k, harmonic=True, f0=f0), t, q, f0, 1)
    c, scale, constrained = project(fit.coefficients, robot, t, q, projection)
    projected = ProjectedFit(
        Fit(c, fit.residual_rms, f0),
        "fourier",
        k,
        True,
        "commanded",
        float(t[0]),
        t,
        q,
        scale,
        constrained,
    )
    fit, summary = finish_fit(projected)  # the distilled rollout's finishing step
    gait = gait_from_fit(
        fit,
        summary,
        robot,
        gait_id or f"{robot.name}-acf-k{k}h",
        "periodic",
        source="the keyframe waves",
    )
    note = (
        f"Annealed Chain Fitting baseline (Hatton & Choset 2010): {result.keyframes_per_cycle} "
        f"keyframes per cycle over {(result.keyframe_t.size - 1) // result.keyframes_per_cycle} "
        f"cycle(s), {result.windup.count} windup and {result.jumps.count} jump events; "
        + gait.provenance.note
    )
    provenance = gait.provenance.model_copy(update={"note": note})
    return parse_gait(dump_gait(gait.model_copy(update={"provenance": provenance})))
