"""A rollout's periodic part as a fit made certifiable: the signal, the transient, the exact
period, the limits, the time origin (what ``studio.gaits.pipeline`` writes into a gait file).

* The fitted signal is the rollout's guarded set-points at the command rate (``setpoint``, what
  the actuators were told), or ``commanded`` / ``position`` (measured) on request.
* The start-up transient is dropped (:func:`studio.gaits.fit.periodic_start`).
* A fourier fit's frequencies are moved onto one grid (:func:`commensurate`), so the gait has
  an exact period and its proved bounds are tight (``shared.gaiteval.gait_bounds``).
* The fit is moved into the limits (``studio.gaits.limits.project``); the file's provenance
  names the joints that were re-fitted or scaled.
* The time origin moves to the instant of one period whose pose is closest to the zero pose
  (smallest largest |φ_n|), so the ramp-in from rest has the least to cover.

The expensive part, :func:`project_rollout`, is done once; :func:`finish_fit` completes it
cheaply, once per amplitude back-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from shared.gaiteval import GaitCoefficients, positions
from shared.robot import RobotDescription
from studio.errors import FitError
from studio.gaits.fit import (
    Fit,
    _fit_at,
    fit_fourier,
    fit_serpentoid,
    fundamental_frequency,
    periodic_start,
)
from studio.gaits.limits import Projection, project
from studio.task.rollout import Rollout

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Form = Literal["fourier", "serpentoid"]
Signal = Literal["setpoint", "commanded", "position"]
FREQUENCY_QUANTUM = 2.0**-24  # Hz: frequencies are multiples of a grid step that is one of this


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
