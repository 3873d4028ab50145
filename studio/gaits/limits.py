"""A gait's coefficients moved into the certified limits, and its ramps' durations under them.

* A joint whose fit would exceed ``RATE_HEADROOM`` (90 %) of the set-point rate or acceleration
  limit, or leave the envelope (less ``ENVELOPE_HEADROOM``), is re-fitted to the data by least
  squares under those limits (:func:`project`, ``constrained``), or has its harmonics rolled off
  (``lowpass``); only what that still misses is scaled down (:func:`scale_into_limits`, also
  what search and the tuned serpentoid project every candidate with).
* The ramp times are the shortest that keep the blend under the set-point rate limit with 20 %
  to spare (``onboard.schedule.ramp_duration``), at least 1 s (:func:`ramps`).

Units: rad, rad/s, rad/s², s.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from onboard.schedule import RampWindows, ramp_duration
from shared.gaiteval import GaitBounds, GaitCoefficients, analytic_bounds, gait_bounds
from shared.robot import RobotDescription
from studio.errors import FitError
from studio.extras import require
from studio.gaits.certify import acceleration_limits
from studio.gaits.fit import (
    TWO_PI,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Projection = Literal["scale", "lowpass", "constrained"]
RATE_HEADROOM = 0.9  # gaits and ramps use at most this share of the set-point rate limit
ENVELOPE_HEADROOM = 0.02  # rad kept inside the certified envelope by a projected gait
MIN_RAMP = 1.0  # s
CONSTRAINT_STEP = 2e-3  # s between the instants where :func:`project` imposes the limits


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
