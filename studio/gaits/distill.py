"""Rollout → gait file: fit the periodic part, choose the time origin and the ramps.

* The fitted signal is the rollout's guarded set-points at the command rate (``setpoint``, what
  the actuators were told), or ``commanded`` / ``position`` (measured) on request.
* The start-up transient is dropped (:func:`studio.gaits.fit.periodic_start`).
* A fourier fit's frequencies are moved onto one grid (:func:`commensurate`), so the gait has
  an exact period and its proved bounds are tight (``shared.gaiteval.gait_bounds``).
* A joint whose fit would exceed 90 % of the set-point rate or acceleration limit, or leave the
  envelope, is re-fitted to the data by least squares under those limits (:func:`project`);
  only what that still misses is scaled down.  The file's provenance names those joints.
* The time origin moves to the instant of one period whose pose is closest to the zero pose
  (smallest largest |φ_n|), so the ramp-in from rest has the least to cover; the ramp times are
  the shortest that keep the blend under the set-point rate limit with 20 % to spare
  (``onboard.schedule.ramp_duration``), at least 1 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from onboard.schedule import RampWindows, ramp_duration
from shared import __version__
from shared.gaiteval import GaitBounds, GaitCoefficients, analytic_bounds, gait_bounds, positions
from shared.gaitfile import (
    FourierComponent,
    FourierForm,
    FourierJoint,
    GaitFile,
    JointResidual,
    Provenance,
    RobotRef,
    SerpentoidForm,
    SerpentoidJoint,
)
from shared.robot import RobotDescription, description_hash
from studio.errors import FitError
from studio.extras import require
from studio.gaits.certify import acceleration_limits, now_utc
from studio.gaits.fit import (
    TWO_PI,
    Fit,
    _fit_at,
    fit_fourier,
    fit_serpentoid,
    fundamental_frequency,
    periodic_start,
    serpentoid_terms,
)
from studio.task.rollout import Rollout

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Form = Literal["fourier", "serpentoid"]
Signal = Literal["setpoint", "commanded", "position"]
Projection = Literal["scale", "lowpass", "constrained"]
RATE_HEADROOM = 0.9  # gaits and ramps use at most this share of the set-point rate limit
ENVELOPE_HEADROOM = 0.02  # rad kept inside the certified envelope by a projected gait
MIN_RAMP = 1.0  # s
FREQUENCY_QUANTUM = 2.0**-24  # Hz: frequencies are multiples of a grid step that is one of this
CONSTRAINT_STEP = 2e-3  # s between the instants where :func:`project` imposes the limits


@dataclass(frozen=True)
class FitSummary:
    form: Form
    k: int
    harmonic: bool
    signal: Signal
    fundamental_hz: float
    transient: float  # s dropped from the start of the rollout
    fitted_span: float  # s of rollout fitted
    residual_rms: FloatArray  # (joint,) rad, of the projected gait against the data
    scale: FloatArray  # (joint,) uniform amplitude scale of :func:`project`'s fallback (1: none)
    constrained: BoolArray  # (joint,) re-fitted under the limits by :func:`project`


def trajectory(rollout: Rollout, signal: Signal) -> tuple[FloatArray, FloatArray]:
    """(t, q) of the rollout's ``signal``, uniformly sampled."""
    if signal == "setpoint":
        return rollout.setpoint_time, rollout.setpoint
    if signal == "commanded":
        return rollout.time, rollout.commanded
    if signal == "position":
        return rollout.time, rollout.position
    raise FitError(f"signal is setpoint, commanded or position, got {signal!r}")


def best_origin(c: GaitCoefficients, period: float, samples: int = 400) -> float:
    """The instant within one period whose pose has the smallest largest |φ_n|, s."""
    t = np.linspace(0.0, period, samples, endpoint=False)
    worst = np.abs(positions(c, t)).max(axis=1)
    return float(t[int(np.argmin(worst))])


def ramps(c: GaitCoefficients, robot: RobotDescription) -> tuple[float, float]:
    """(ramp_in, ramp_out) s: from the zero pose onto the gait, and from anywhere on the gait to
    zero, under the set-point rate limit (see :mod:`onboard.schedule`).  The gait runs on
    during the ramp-in, so the blend's distance is the gait's whole reach, max |φ|, not |φ(0)|
    (which let a ramp onto a gait that starts near zero be short enough for the rate guard to
    clamp it)."""
    bounds = gait_bounds(c)
    limit = robot.velocity_limits()
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    ramp_in = ramp_duration(
        bounds.max_abs_position, bounds.max_abs_velocity, limit, windows.in_width
    )
    ramp_out = ramp_duration(
        bounds.max_abs_position, bounds.max_abs_velocity, limit, windows.out_width
    )
    return max(MIN_RAMP, math.ceil(ramp_in * 10) / 10), max(MIN_RAMP, math.ceil(ramp_out * 10) / 10)


def scale_into_limits(
    c: GaitCoefficients, robot: RobotDescription
) -> tuple[GaitCoefficients, FloatArray]:
    """The fit made certifiable by uniform down-scaling: the offset clipped into the envelope,
    then each joint's sines scaled (never grown) so that its proved velocity and acceleration
    bounds (``shared.gaiteval.gait_bounds``, which scale with the amplitudes) stay within
    ``RATE_HEADROOM`` of the limits and its range inside the envelope.  Returns (coefficients,
    scale per joint).  The wave keeps its shape and phase relations, only smaller."""
    lower, upper = _envelope(robot)
    offset = np.clip(c.offset, lower, upper)
    clipped = GaitCoefficients(offset, c.amplitude, c.frequency_hz, c.phase)
    bounds = gait_bounds(clipped)
    above, below = bounds.highest - offset, offset - bounds.lowest
    rate = RATE_HEADROOM * robot.velocity_limits()
    accel = RATE_HEADROOM * acceleration_limits(robot)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.minimum.reduce(
            [
                np.ones_like(offset),
                np.where(bounds.max_abs_velocity > rate, rate / bounds.max_abs_velocity, 1.0),
                np.where(
                    bounds.max_abs_acceleration > accel, accel / bounds.max_abs_acceleration, 1.0
                ),
                np.where(above > upper - offset, (upper - offset) / above, 1.0),
                np.where(below > offset - lower, (offset - lower) / below, 1.0),
            ]
        )
    scale = np.where(scale < 1.0, scale * (1.0 - 1e-9), 1.0)  # the bounds' rounding
    return (
        GaitCoefficients(offset, c.amplitude * scale[:, None], c.frequency_hz, c.phase),
        scale,
    )


def roll_off_into_limits(c: GaitCoefficients, robot: RobotDescription) -> GaitCoefficients:
    """Each joint whose proved bounds miss a limit keeps its sines below a cutoff f_c and has
    every faster one scaled by (f_c / f)²: a second-order low-pass, with f_c the highest
    (bisection on a log scale, 40 steps) that keeps the rate and acceleration within
    ``RATE_HEADROOM`` of the limits.  The slow wave that carries the motion stays whole; the
    harmonics that cost rate and acceleration go first.  What the roll-off cannot fix (a joint
    whose slowest sine alone is too fast or too far) is left to :func:`scale_into_limits`."""
    rate = RATE_HEADROOM * robot.velocity_limits()
    accel = RATE_HEADROOM * acceleration_limits(robot)
    amplitude = c.amplitude.copy()

    def rolled(j: int, cutoff: float) -> FloatArray:
        f = c.frequency_hz[j]
        with np.errstate(divide="ignore"):
            gain = np.where(f > cutoff, (cutoff / np.maximum(f, 1e-300)) ** 2, 1.0)
        return np.asarray(c.amplitude[j] * gain)

    def fits(j: int, row: FloatArray) -> bool:
        one = GaitCoefficients(
            c.offset[j : j + 1], row[None, :], c.frequency_hz[j : j + 1], c.phase[j : j + 1]
        )
        b = gait_bounds(one)
        return bool(b.max_abs_velocity[0] <= rate[j] and b.max_abs_acceleration[0] <= accel[j])

    for j in range(c.n_joints):
        moving = c.frequency_hz[j][c.amplitude[j] > 0.0]
        if moving.size < 2 or fits(j, c.amplitude[j]):
            continue
        low, high = float(moving.min()), float(moving.max())
        if not fits(j, rolled(j, low)):
            amplitude[j] = rolled(j, low)
            continue
        for _ in range(40):
            middle = math.sqrt(low * high)
            low, high = (middle, high) if fits(j, rolled(j, middle)) else (low, middle)
        amplitude[j] = rolled(j, low)
    return GaitCoefficients(c.offset, amplitude, c.frequency_hz, c.phase)


def _envelope(robot: RobotDescription) -> tuple[FloatArray, FloatArray]:
    lower, upper = robot.safe_position_limits()
    return lower + ENVELOPE_HEADROOM, upper - ENVELOPE_HEADROOM


def commensurate(fit: Fit, t: FloatArray, q: FloatArray, f0: float, periods: int = 1) -> Fit:
    """The fit with every frequency moved to the nearest multiple of one grid step Δ ≈ f0 /
    ``periods`` (Δ itself a multiple of 2⁻²⁴ Hz), then its offsets, amplitudes and phases
    re-fitted by linear least squares to (t, q).  Such a gait has an exact period of at most
    1/Δ, so its proved bounds can be tightened by sampling that period
    (``shared.gaiteval.gait_bounds``).  A harmonic fit uses ``periods`` = 1 (its frequencies
    are already multiples of f0); an independent fit uses the whole periods in its data, the
    grid of the paper's FFT bins."""
    if not (math.isfinite(f0) and f0 > 0.0) or periods < 1:
        raise FitError(f"need f0 > 0 and periods ≥ 1, got {f0} and {periods}")
    step = max(FREQUENCY_QUANTUM, round(f0 / periods / FREQUENCY_QUANTUM) * FREQUENCY_QUANTUM)
    c = fit.coefficients
    frequencies = []
    for j in range(c.n_joints):
        moving = c.frequency_hz[j][c.amplitude[j] > 0.0]
        orders = np.unique(np.maximum(1.0, np.round(moving / step)))
        frequencies.append(orders * step if orders.size else np.array([step]))
    width = max(f.size for f in frequencies)
    padded = [np.pad(f, (0, width - f.size), constant_values=f[-1] + step) for f in frequencies]
    refit = _fit_at(t, q, padded, fundamental_hz=fit.fundamental_hz)
    # Columns added only to pad a joint to the common K carry no motion.
    amplitude = refit.coefficients.amplitude.copy()
    for j, f in enumerate(frequencies):
        amplitude[j, f.size :] = 0.0
    r = refit.coefficients
    coefficients = GaitCoefficients(r.offset, amplitude, r.frequency_hz, r.phase)
    residual = q - positions(coefficients, t)
    return Fit(coefficients, np.sqrt(np.mean(residual**2, axis=0)), fit.fundamental_hz)


def _rows(t: FloatArray, frequencies: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Design rows of φ, φ̇, φ̈ in the weights [β, b_k (sin), c_k (cos)] at times ``t``."""
    omega = TWO_PI * frequencies
    arg = omega[None, :] * t[:, None]
    sin, cos = np.sin(arg), np.cos(arg)
    ones, zeros = np.ones((t.size, 1)), np.zeros((t.size, 1))
    position = np.concatenate([ones, sin, cos], axis=1)
    velocity = np.concatenate([zeros, omega * cos, -omega * sin], axis=1)
    acceleration = np.concatenate([zeros, -(omega**2) * sin, -(omega**2) * cos], axis=1)
    return position, velocity, acceleration


def _constrained_weights(
    t: FloatArray,
    y: FloatArray,
    frequencies: FloatArray,
    period: float,
    limits: tuple[float, float, float, float],
) -> FloatArray:
    """Least-squares weights of one joint's sines to its data, with φ inside [low, high],
    |φ̇| ≤ rate and |φ̈| ≤ accel at the samples of one period (cutting planes: only the
    samples the current solution violates enter the SLSQP problem, until none does)."""
    optimize = require("scipy.optimize")
    low, high, rate, accel = limits
    design = _rows(t, frequencies)[0]
    gram = design.T @ design / t.size
    target = design.T @ y / t.size
    # numpy's stubs widen lstsq to floating[Any]: it is float64 here.
    weights = np.linalg.lstsq(design, y, rcond=None)[0].astype(np.float64, copy=False)
    count = max(16, math.ceil(period / CONSTRAINT_STEP))
    samples = np.arange(count, dtype=np.float64) * (period / count)
    position, velocity, acceleration = _rows(samples, frequencies)
    # Each row r with bound u reads r·w ≤ u.
    rows = np.concatenate([position, -position, velocity, -velocity, acceleration, -acceleration])
    upper = np.repeat([high, -low, rate, rate, accel, accel], count)
    active = np.zeros(rows.shape[0], dtype=bool)
    for _ in range(30):
        violated = rows @ weights > upper + 1e-12
        if not violated.any():
            return weights
        active |= violated
        a, u = rows[active], upper[active]
        result = optimize.minimize(
            lambda w: float(w @ gram @ w - 2.0 * target @ w),
            weights,
            jac=lambda w: 2.0 * (gram @ w - target),
            method="SLSQP",
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda w, a=a, u=u: u - a @ w,
                    "jac": lambda w, a=a: -a,
                }
            ],
            options={"maxiter": 300, "ftol": 1e-12},
        )
        weights = np.asarray(result.x, dtype=np.float64)
    return weights


def _outside(
    b: GaitBounds, lower: FloatArray, upper: FloatArray, rate: FloatArray, accel: FloatArray
) -> BoolArray:
    """Joints whose proved bounds miss the rate or acceleration limit or leave the envelope."""
    result: BoolArray = (
        (b.max_abs_velocity > rate)
        | (b.max_abs_acceleration > accel)
        | (b.lowest < lower)
        | (b.highest > upper)
    )
    return result


def project(
    c: GaitCoefficients,
    robot: RobotDescription,
    t: FloatArray,
    q: FloatArray,
    method: Projection = "scale",
) -> tuple[GaitCoefficients, FloatArray, BoolArray]:
    """The fit made certifiable: ``scale`` (default) by :func:`scale_into_limits` alone;
    ``constrained`` by least squares under the limits first, then scaling what that misses.

    ``constrained`` keeps the most of the fit in joint space, but measured on the committed
    policies it replays *less* distance than scaling (docs/results.md, "Distillation"): it
    flattens each offending joint's peaks on its own and so bends the travelling wave, where
    scaling keeps the wave's shape and phase relations.  ``lowpass`` (:func:`roll_off_into_limits`)
    keeps the slow wave whole and damps the harmonics first.

    Joints whose proved bounds (``shared.gaiteval.gait_bounds``) already keep the set-point
    rate and acceleration within ``RATE_HEADROOM`` of their limits and the range inside the
    envelope less ``ENVELOPE_HEADROOM`` are untouched.  Any other joint is re-fitted to the data
    (t, q) by least squares *subject to* those limits at the samples of one period (spaced
    ``CONSTRAINT_STEP``), each tightened by the next derivative's bound × half that spacing, so
    that the sampled constraints imply the limits between samples too.  Whatever still misses a
    limit (a gait without a short exact period, a solver that gave up) is scaled down
    uniformly (:func:`scale_into_limits`).  Returns (coefficients, uniform scale per joint,
    which joints the constrained fit changed)."""
    if method not in ("scale", "lowpass", "constrained"):
        raise FitError(f"projection is scale, lowpass or constrained, got {method!r}")
    if method == "lowpass":
        c = roll_off_into_limits(c, robot)
    lower, upper = _envelope(robot)
    rate = RATE_HEADROOM * robot.velocity_limits()
    accel = RATE_HEADROOM * acceleration_limits(robot)
    bounds = gait_bounds(c)
    period = bounds.period if method == "constrained" else None
    offending = _outside(bounds, lower, upper, rate, accel)
    offset, amplitude, phase = c.offset.copy(), c.amplitude.copy(), c.phase.copy()
    changed = np.zeros(c.n_joints, dtype=bool)
    if period is not None:
        analytic = analytic_bounds(c)
        omega = c.angular_frequency
        jerk = (np.abs(c.amplitude) * omega**3).sum(axis=1)
        half = 0.5 * CONSTRAINT_STEP
        for j in np.flatnonzero(offending):
            moving = c.amplitude[j] > 0.0
            frequencies = c.frequency_hz[j][moving]
            # Margins for between the samples, from the unconstrained fit's bounds (a projected
            # fit that grew past them is caught by the final check below).
            v_margin = 2.0 * analytic.max_abs_velocity[j] * half
            limits = (
                lower[j] + v_margin,
                upper[j] - v_margin,
                rate[j] - 2.0 * analytic.max_abs_acceleration[j] * half,
                accel[j] - 2.0 * jerk[j] * half,
            )
            if limits[0] >= limits[1] or limits[2] <= 0.0 or limits[3] <= 0.0:
                continue
            weights = _constrained_weights(t, q[:, j], frequencies, period, limits)
            k = frequencies.size
            offset[j] = weights[0]
            amplitude[j] = 0.0
            amplitude[j, np.flatnonzero(moving)] = np.hypot(weights[1 : 1 + k], weights[1 + k :])
            phase[j, np.flatnonzero(moving)] = np.arctan2(weights[1 + k :], weights[1 : 1 + k])
            changed[j] = True
    projected = GaitCoefficients(offset, amplitude, c.frequency_hz, phase)
    still = _outside(gait_bounds(projected), lower, upper, rate, accel)
    scale = np.ones(c.n_joints)
    if still.any():
        scaled, scale_all = scale_into_limits(projected, robot)
        keep = ~still
        scale = np.where(keep, 1.0, scale_all)
        projected = GaitCoefficients(
            np.where(keep, projected.offset, scaled.offset),
            np.where(keep[:, None], projected.amplitude, scaled.amplitude),
            projected.frequency_hz,
            projected.phase,
        )
    return projected, scale, changed


@dataclass(frozen=True)
class ProjectedFit:
    """A rollout's fit made certifiable, before any amplitude back-off and the time shift: the
    expensive part of fitting (:func:`project_rollout`), which :func:`finish_fit` completes
    cheaply, once per back-off scale."""

    fit: Fit  # in the time of the data
    form: Form
    k: int
    harmonic: bool
    signal: Signal
    t_start: float  # s, the rollout's first sample
    t_fit: FloatArray  # the periodic part's times and data
    q_fit: FloatArray
    scale: FloatArray  # (joint,) the projection's amplitude scale
    constrained: BoolArray


def project_rollout(
    rollout: Rollout,
    robot: RobotDescription,
    form: Form,
    k: int,
    harmonic: bool,
    signal: Signal,
    projection: Projection,
) -> ProjectedFit:
    """Fit the rollout's periodic part and project the fit into the limits (see module).  No
    defaults here: ``studio.gaits.pipeline`` holds the one set (``DEFAULT_K`` …)."""
    if list(rollout.joint_names) != list(robot.joint_names):
        raise FitError(f"rollout joints {list(rollout.joint_names)} are not {robot.name}'s")
    t, q = trajectory(rollout, signal)
    f0 = fundamental_frequency(t, q)
    first = periodic_start(t, q, f0)
    t_fit, q_fit = t[first:], q[first:]
    if form == "serpentoid":
        fit, k = fit_serpentoid(t_fit, q_fit, f0=f0), 1
    elif form == "fourier":
        # Independent frequencies are snapped onto the FFT grid below: no use refining them.
        fit = fit_fourier(t_fit, q_fit, k, harmonic=harmonic, f0=f0, refine=False)
        periods = 1 if harmonic else max(1, int((t_fit[-1] - t_fit[0]) * f0))
        fit = commensurate(fit, t_fit, q_fit, fit.fundamental_hz if harmonic else f0, periods)
    else:
        raise FitError(f"form is fourier or serpentoid, got {form!r}")
    coefficients, scale, constrained = project(fit.coefficients, robot, t_fit, q_fit, projection)
    return ProjectedFit(
        Fit(coefficients, fit.residual_rms, fit.fundamental_hz, fit.omega_s),
        form,
        k,
        harmonic and form == "fourier",
        signal,
        float(t[0]),
        t_fit,
        q_fit,
        scale,
        constrained,
    )


def finish_fit(projected: ProjectedFit, amplitude_scale: float = 1.0) -> tuple[Fit, FitSummary]:
    """The projected fit with every joint's sines multiplied by ``amplitude_scale`` (0, 1], the
    offsets kept (``studio.gaits.pipeline.distil``'s back-off for the tracking guard), its
    residual against the data, and its time origin moved (see module)."""
    if not 0.0 < amplitude_scale <= 1.0:
        raise FitError(f"amplitude_scale is in (0, 1], got {amplitude_scale!r}")
    p = projected
    c = p.fit.coefficients
    coefficients = GaitCoefficients(
        c.offset, c.amplitude * amplitude_scale, c.frequency_hz, c.phase
    )
    residual = p.q_fit - positions(coefficients, p.t_fit)
    fit = Fit(
        coefficients, np.sqrt(np.mean(residual**2, axis=0)), p.fit.fundamental_hz, p.fit.omega_s
    )
    # Start the gait where the periodic part began, then at that period's pose nearest zero.
    fit = fit.shifted(float(p.t_fit[0]))
    fit = fit.shifted(best_origin(fit.coefficients, 1.0 / fit.fundamental_hz))
    summary = FitSummary(
        form=p.form,
        k=p.k,
        harmonic=p.harmonic,
        signal=p.signal,
        fundamental_hz=fit.fundamental_hz,
        transient=float(p.t_fit[0] - p.t_start),
        fitted_span=float(p.t_fit[-1] - p.t_fit[0]),
        residual_rms=fit.residual_rms,
        scale=p.scale * amplitude_scale,
        constrained=p.constrained,
    )
    return fit, summary


def fourier_form(c: GaitCoefficients, names: tuple[str, ...]) -> FourierForm:
    """The gait file's fourier form of ``c`` (joints ``names`` in order): each joint's sines
    strongest first, the ones of zero amplitude (padding) left out, phases within [0, 2π)."""
    return FourierForm(
        kind="fourier",
        joints=tuple(
            FourierJoint(
                joint=name,
                offset=float(c.offset[j]),
                components=tuple(
                    FourierComponent(
                        amplitude=float(c.amplitude[j, i]),
                        frequency_hz=float(c.frequency_hz[j, i]),
                        # Within one turn, as the schema has it: a search or a sensitivity
                        # draw that moves a phase past 2π means the same sine.
                        phase=float(c.phase[j, i] % (2.0 * np.pi)),
                    )
                    for i in np.argsort(-c.amplitude[j])
                    if c.amplitude[j, i] > 0.0
                ),
            )
            for j, name in enumerate(names)
        ),
    )


def gait_from_fit(
    fit: Fit,
    summary: FitSummary,
    robot: RobotDescription,
    gait_id: str,
    duration: float | Literal["periodic"],
    rollout: Rollout | None = None,
    rollout_hash: str | None = None,
    source: str | None = None,
) -> GaitFile:
    """An uncertified gait file of ``fit`` for ``robot``; ``source`` names what was fitted in
    its provenance note (default: the rollout's signal)."""
    c = fit.coefficients
    names = robot.joint_names
    if summary.form == "serpentoid":
        omega_t, omega_s, amplitude, offset, delta = serpentoid_terms(fit)
        gait_form: FourierForm | SerpentoidForm = SerpentoidForm(
            kind="serpentoid",
            omega_t=omega_t,
            omega_s=omega_s,
            joints=tuple(
                SerpentoidJoint(joint=name, amplitude=float(a), offset=float(b), phase=float(d))
                for name, a, b, d in zip(names, amplitude, offset, delta, strict=True)
            ),
        )
    else:
        gait_form = fourier_form(c, names)
    ramp_in, ramp_out = ramps(c, robot)
    meta = rollout.meta if rollout is not None else {}
    mode = "harmonics of one shared fundamental" if summary.harmonic else "independent frequencies"
    form_text = (
        "serpentoid (eq. 9, curve_fit)"
        if summary.form == "serpentoid"
        else f"fourier K={summary.k} ({mode})"
    )
    fitted = source if source is not None else f"the rollout's {summary.signal} signal"
    note = (
        f"{form_text} of {fitted}; "
        f"f0 {summary.fundamental_hz:.4f} Hz; "
        f"{summary.transient:.2f} s start-up transient dropped, {summary.fitted_span:.2f} s fitted"
    )
    constrained = [n for n, x in zip(names, summary.constrained, strict=True) if x]
    if constrained:
        note += "; re-fitted under the rate, acceleration and envelope limits: " + ", ".join(
            constrained
        )
    scaled = [f"{n} ×{s:.3f}" for n, s in zip(names, summary.scale, strict=True) if s < 1.0]
    if scaled:
        note += "; amplitudes scaled to stay certifiable: " + ", ".join(scaled)
    return GaitFile(
        schema_version=1,
        gait_id=gait_id,
        robot=RobotRef(name=robot.name, description_hash=description_hash(robot)),
        form=gait_form,
        duration=duration,
        ramp_in=ramp_in,
        ramp_out=ramp_out,
        provenance=Provenance(
            created_at=now_utc(),
            code_version=__version__,
            policy_hash=meta.get("policy_hash"),
            rollout_hash=rollout_hash,
            fit_residuals=tuple(
                JointResidual(joint=name, rms=float(r))
                for name, r in zip(names, summary.residual_rms, strict=True)
            ),
            note=note,
        ),
    )
