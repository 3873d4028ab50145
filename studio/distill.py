"""Rollout → gait file: fit the periodic part, choose the time origin and the ramps.

* The fitted signal is the rollout's guarded set-points at the command rate (``setpoint``, what
  the actuators were told), or ``commanded`` / ``position`` (measured) on request.
* The start-up transient is dropped (:func:`studio.fit.periodic_start`).
* Each joint's amplitudes are scaled down where needed to keep the velocity bound within 90 % of
  the set-point rate limit and the reach inside the envelope (:func:`project`; the file's
  provenance says which joints and by how much).
* The time origin moves to the instant of one period whose pose is closest to the zero pose
  (smallest largest |φ_n|), so the ramp-in from rest has the least to cover; the ramp times are
  the shortest that keep the blend under the set-point rate limit with 20 % to spare
  (``onboard.schedule.ramp_duration``), at least 1 s.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from onboard.schedule import RampWindows, ramp_duration
from shared import __version__
from shared.gaiteval import GaitCoefficients, analytic_bounds, positions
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
from studio.fit import (
    Fit,
    fit_fourier,
    fit_serpentoid,
    fundamental_frequency,
    periodic_start,
    serpentoid_terms,
)
from studio.rollout import Rollout

FloatArray = npt.NDArray[np.float64]
Form = Literal["fourier", "serpentoid"]
Signal = Literal["setpoint", "commanded", "position"]
RATE_HEADROOM = 0.9  # gaits and ramps use at most this share of the set-point rate limit
ENVELOPE_HEADROOM = 0.02  # rad kept inside the certified envelope by a projected gait
MIN_RAMP = 1.0  # s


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
    scale: FloatArray  # (joint,) amplitude scale of :func:`project` (1: untouched)


def now_utc() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def trajectory(rollout: Rollout, signal: Signal) -> tuple[FloatArray, FloatArray]:
    """(t, q) of the rollout's ``signal``, uniformly sampled."""
    if signal == "setpoint":
        return rollout.setpoint_time, rollout.setpoint
    if signal == "commanded":
        return rollout.time, rollout.commanded
    if signal == "position":
        return rollout.time, rollout.position
    raise ValueError(f"signal is setpoint, commanded or position, got {signal!r}")


def best_origin(c: GaitCoefficients, period: float, samples: int = 400) -> float:
    """The instant within one period whose pose has the smallest largest |φ_n|, s."""
    t = np.linspace(0.0, period, samples, endpoint=False)
    worst = np.abs(positions(c, t)).max(axis=1)
    return float(t[int(np.argmin(worst))])


def ramps(c: GaitCoefficients, robot: RobotDescription) -> tuple[float, float]:
    """(ramp_in, ramp_out) s: from the zero pose onto φ(0), and from anywhere on the gait to
    zero, under the set-point rate limit (see :mod:`onboard.schedule`)."""
    bounds = analytic_bounds(c)
    limit = robot.velocity_limits()
    start = np.abs(positions(c, 0.0))
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    ramp_in = ramp_duration(start, bounds.max_abs_velocity, limit, windows.in_width)
    ramp_out = ramp_duration(
        bounds.max_abs_position, bounds.max_abs_velocity, limit, windows.out_width
    )
    return max(MIN_RAMP, math.ceil(ramp_in * 10) / 10), max(MIN_RAMP, math.ceil(ramp_out * 10) / 10)


def project(c: GaitCoefficients, robot: RobotDescription) -> tuple[GaitCoefficients, FloatArray]:
    """The fit made certifiable: each joint's sines scaled (never grown) so that its velocity
    bound stays within ``RATE_HEADROOM`` of the rate limit and its reach inside the certified
    envelope; the offset is clipped into the envelope first.  Returns (coefficients, scale per
    joint).  An RL policy often drives set-points at the rate limit, which a sum of sines can
    only approach from inside."""
    lower, upper = robot.safe_position_limits()
    lower, upper = lower + ENVELOPE_HEADROOM, upper - ENVELOPE_HEADROOM
    offset = np.clip(c.offset, lower, upper)
    bounds = analytic_bounds(c)
    reach = np.abs(c.amplitude).sum(axis=1)
    room = np.minimum(offset - lower, upper - offset)
    rate = RATE_HEADROOM * robot.velocity_limits()
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.minimum.reduce(
            [
                np.ones_like(offset),
                np.where(bounds.max_abs_velocity > rate, rate / bounds.max_abs_velocity, 1.0),
                np.where(reach > room, room / reach, 1.0),
            ]
        )
    return (
        GaitCoefficients(offset, c.amplitude * scale[:, None], c.frequency_hz, c.phase),
        scale,
    )


def fit_rollout(
    rollout: Rollout,
    robot: RobotDescription,
    form: Form = "fourier",
    k: int = 8,
    harmonic: bool = False,
    signal: Signal = "setpoint",
) -> tuple[Fit, FitSummary]:
    """Fit the rollout's periodic part; the fit's time origin is already moved (see module)."""
    if list(rollout.joint_names) != list(robot.joint_names):
        raise ValueError(f"rollout joints {list(rollout.joint_names)} are not {robot.name}'s")
    t, q = trajectory(rollout, signal)
    f0 = fundamental_frequency(t, q)
    first = periodic_start(t, q, f0)
    t_fit, q_fit = t[first:], q[first:]
    if form == "serpentoid":
        fit, k = fit_serpentoid(t_fit, q_fit, f0=f0), 1
    elif form == "fourier":
        fit = fit_fourier(t_fit, q_fit, k, harmonic=harmonic, f0=f0)
    else:
        raise ValueError(f"form is fourier or serpentoid, got {form!r}")
    coefficients, scale = project(fit.coefficients, robot)
    residual = q_fit - positions(coefficients, t_fit)
    fit = Fit(coefficients, np.sqrt(np.mean(residual**2, axis=0)), fit.fundamental_hz, fit.omega_s)
    # Start the gait where the periodic part began, then at that period's pose nearest zero.
    fit = fit.shifted(float(t_fit[0]))
    fit = fit.shifted(best_origin(fit.coefficients, 1.0 / fit.fundamental_hz))
    summary = FitSummary(
        form=form,
        k=k,
        harmonic=harmonic and form == "fourier",
        signal=signal,
        fundamental_hz=fit.fundamental_hz,
        transient=float(t_fit[0] - t[0]),
        fitted_span=float(t_fit[-1] - t_fit[0]),
        residual_rms=fit.residual_rms,
        scale=scale,
    )
    return fit, summary


def gait_from_fit(
    fit: Fit,
    summary: FitSummary,
    robot: RobotDescription,
    gait_id: str,
    duration: float | Literal["periodic"],
    rollout: Rollout | None = None,
    rollout_hash: str | None = None,
) -> GaitFile:
    """An uncertified gait file of ``fit`` for ``robot``."""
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
        gait_form = FourierForm(
            kind="fourier",
            joints=tuple(
                FourierJoint(
                    joint=name,
                    offset=float(c.offset[j]),
                    components=tuple(
                        FourierComponent(
                            amplitude=float(c.amplitude[j, i]),
                            frequency_hz=float(c.frequency_hz[j, i]),
                            phase=float(c.phase[j, i]),
                        )
                        for i in np.argsort(-c.amplitude[j])
                        if c.amplitude[j, i] > 0.0
                    ),
                )
                for j, name in enumerate(names)
            ),
        )
    ramp_in, ramp_out = ramps(c, robot)
    meta = rollout.meta if rollout is not None else {}
    mode = "harmonics of one shared fundamental" if summary.harmonic else "independent frequencies"
    form_text = (
        "serpentoid (eq. 9, curve_fit)"
        if summary.form == "serpentoid"
        else f"fourier K={summary.k} ({mode})"
    )
    note = (
        f"{form_text} of the rollout's {summary.signal} signal; "
        f"f0 {summary.fundamental_hz:.4f} Hz; "
        f"{summary.transient:.2f} s start-up transient dropped, {summary.fitted_span:.2f} s fitted"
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
