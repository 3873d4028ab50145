"""Gait evaluation: one vectorized φ(t), φ̇(t), φ̈(t) for all joints, and their analytic bounds.

Certification, simulation replay and the robot's executor all call these functions, so what was
proved is what runs.  Both gait forms reduce to the same arrays (offset β, and per joint K sines of
amplitude A, frequency f, phase δ); a serpentoid is K = 1 with f = ω_t / 2π and δ = ω_s n + δ_n.

Shapes: ``t`` a scalar gives ``(joint,)``; ``t`` of shape ``(time,)`` gives ``(time, joint)``.
Units: seconds in; rad, rad/s, rad/s² out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import numpy.typing as npt

from shared.gaitfile import FourierForm, GaitFile, SerpentoidForm

FloatArray = npt.NDArray[np.float64]
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class GaitCoefficients:
    """A gait as arrays: ``offset`` (joint,), ``amplitude``/``frequency_hz``/``phase`` (joint, K).

    Joints with fewer than K sines are padded with zero amplitude, which evaluates to nothing.
    """

    offset: FloatArray
    amplitude: FloatArray
    frequency_hz: FloatArray
    phase: FloatArray

    def __post_init__(self) -> None:
        n_joints = self.offset.shape[0]
        if self.offset.ndim != 1:
            raise ValueError(f"offset must be (joint,), got shape {self.offset.shape}")
        for name in ("amplitude", "frequency_hz", "phase"):
            array: FloatArray = getattr(self, name)
            if array.ndim != 2 or array.shape[0] != n_joints:
                raise ValueError(f"{name} must be ({n_joints}, K), got shape {array.shape}")
            if array.shape != self.amplitude.shape:
                raise ValueError(f"{name} shape {array.shape} != amplitude {self.amplitude.shape}")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name} holds NaN or inf")
        if not np.all(np.isfinite(self.offset)):
            raise ValueError("offset holds NaN or inf")

    @property
    def n_joints(self) -> int:
        return int(self.offset.shape[0])

    @property
    def angular_frequency(self) -> FloatArray:
        """2π f, rad/s, (joint, K)."""
        return self._derived()[0]

    @property
    def amplitude_rate(self) -> FloatArray:
        """A · 2π f, rad/s, (joint, K): the velocity amplitude of every sine."""
        return self._derived()[1]

    def _derived(self) -> tuple[FloatArray, FloatArray]:
        cached: tuple[FloatArray, FloatArray] | None = self.__dict__.get("_cache")
        if cached is None:
            omega = TWO_PI * self.frequency_hz
            cached = (omega, self.amplitude * omega)
            object.__setattr__(self, "_cache", cached)  # frozen: computed once, on first use
        return cached


def coefficients(gait: GaitFile | FourierForm | SerpentoidForm) -> GaitCoefficients:
    """The array form of a gait (or of its ``form``), joints in the gait's order."""
    form = gait.form if isinstance(gait, GaitFile) else gait
    n_joints = len(form.joints)
    if isinstance(form, SerpentoidForm):
        index = np.arange(n_joints, dtype=np.float64)
        return GaitCoefficients(
            offset=np.array([j.offset for j in form.joints], dtype=np.float64),
            amplitude=np.array([[j.amplitude] for j in form.joints], dtype=np.float64),
            frequency_hz=np.full((n_joints, 1), form.omega_t / TWO_PI),
            phase=(form.omega_s * index + np.array([j.phase for j in form.joints]))[:, None],
        )
    k = max(1, *(len(j.components) for j in form.joints))
    amplitude = np.zeros((n_joints, k))
    frequency = np.zeros((n_joints, k))
    phase = np.zeros((n_joints, k))
    for row, joint in enumerate(form.joints):
        for col, component in enumerate(joint.components):
            amplitude[row, col] = component.amplitude
            frequency[row, col] = component.frequency_hz
            phase[row, col] = component.phase
    offset = np.array([j.offset for j in form.joints], dtype=np.float64)
    return GaitCoefficients(offset, amplitude, frequency, phase)


def _angles(c: GaitCoefficients, t: float | FloatArray) -> tuple[FloatArray, bool]:
    times = np.asarray(t, dtype=np.float64)
    scalar = times.ndim == 0
    if times.ndim > 1:
        raise ValueError(f"t must be a scalar or (time,), got shape {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ValueError("t holds NaN or inf")
    # (time, joint, K): the argument of every sine at every instant.
    theta = c.angular_frequency[None, :, :] * np.atleast_1d(times)[:, None, None] + c.phase
    return theta, scalar


def evaluate(c: GaitCoefficients, t: float | FloatArray) -> tuple[FloatArray, FloatArray]:
    """φ(t) (rad) and φ̇(t) (rad/s) of every joint at once."""
    if isinstance(t, float | int):
        return _evaluate_now(c, float(t))
    theta, scalar = _angles(c, t)
    position = c.offset + np.einsum("tjk,jk->tj", np.sin(theta), c.amplitude)
    velocity = np.einsum("tjk,jk->tj", np.cos(theta), c.amplitude * c.angular_frequency)
    if scalar:
        return position[0], velocity[0]
    return position, velocity


def _evaluate_now(c: GaitCoefficients, t: float) -> tuple[FloatArray, FloatArray]:
    """One instant (the robot's every cycle): (joint, K) arrays only, no time axis."""
    if not math.isfinite(t):
        raise ValueError("t holds NaN or inf")
    theta = c.angular_frequency * t + c.phase
    position = c.offset + (c.amplitude * np.sin(theta)).sum(axis=1)
    velocity = (c.amplitude_rate * np.cos(theta)).sum(axis=1)
    return position, velocity


class GaitClock:
    """φ(t), φ̇(t) of every joint on a fixed-step schedule, as :func:`evaluate` gives them but
    without a sine per call: the robot's hot path.

    Each sine is kept as a phasor e^{i(2πf t + δ)}.  When ``t`` is the previous call's plus ``dt``
    (to rounding), every phasor is turned by the constant e^{i 2πf dt} — one complex multiply
    per sine instead of a sine and a cosine; any other ``t`` (the first call, a restarted
    schedule, a jump), and every ``resync_every``-th step, computes the phasors exactly from
    ``t``.  Between resyncs the rounding of the turns accumulates to at most about
    ``resync_every`` · 1e-16 relative, far below the MIT codec's position resolution, so what
    runs is what was certified.  Returned arrays are owned by the caller.
    """

    def __init__(self, c: GaitCoefficients, dt: float, resync_every: int = 1000) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        if resync_every < 1:
            raise ValueError(f"resync_every must be at least 1, got {resync_every}")
        self.coefficients = c
        self.dt = dt
        self.resync_every = resync_every
        self._turn = np.exp(1j * c.angular_frequency * dt)
        self._phasor = np.empty(c.amplitude.shape, dtype=np.complex128)
        self._t: float | None = None
        self._since_sync = 0
        self.resyncs = 0  # exact evaluations so far (diagnostics)

    def _on_schedule(self, t: float) -> bool:
        if self._t is None or self._since_sync >= self.resync_every:
            return False
        expected = self._t + self.dt
        return abs(t - expected) <= 16.0 * math.ulp(max(abs(expected), self.dt))

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray]:
        """φ(t) (rad) and φ̇(t) (rad/s), ``(joint,)`` each.  Raises ValueError on NaN/inf."""
        if not math.isfinite(t):
            raise ValueError("t holds NaN or inf")
        c = self.coefficients
        if self._on_schedule(t):
            np.multiply(self._phasor, self._turn, out=self._phasor)
            self._since_sync += 1
        else:
            np.exp(1j * (c.angular_frequency * t + c.phase), out=self._phasor)
            self._since_sync = 0
            self.resyncs += 1
        self._t = t
        position = c.offset + np.einsum("jk,jk->j", c.amplitude, self._phasor.imag)
        velocity = np.einsum("jk,jk->j", c.amplitude_rate, self._phasor.real)
        return position, velocity


def positions(c: GaitCoefficients, t: float | FloatArray) -> FloatArray:
    """φ(t), rad."""
    return evaluate(c, t)[0]


def velocities(c: GaitCoefficients, t: float | FloatArray) -> FloatArray:
    """φ̇(t), rad/s."""
    return evaluate(c, t)[1]


def accelerations(c: GaitCoefficients, t: float | FloatArray) -> FloatArray:
    """φ̈(t), rad/s²."""
    theta, scalar = _angles(c, t)
    acceleration: FloatArray = -np.einsum(
        "tjk,jk->tj", np.sin(theta), c.amplitude * c.angular_frequency**2
    )
    return acceleration[0] if scalar else acceleration


@dataclass(frozen=True)
class GaitBounds:
    """Proved bounds over all t, per joint, shape (joint,): the position range
    [``lowest``, ``highest``] (rad), |φ| (rad), |φ̇| (rad/s) and |φ̈| (rad/s²).

    ``period`` is the gait's exact period (s) when the bounds were tightened by sampling one
    period (:func:`gait_bounds`), else None (the triangle-inequality bounds alone).
    """

    lowest: FloatArray
    highest: FloatArray
    max_abs_position: FloatArray
    max_abs_velocity: FloatArray
    max_abs_acceleration: FloatArray
    period: float | None = None
    samples: int | None = None  # instants of the period that were sampled (None: not sampled)


AnalyticBounds = GaitBounds  # the name certificates were described with before tightening


def analytic_bounds(c: GaitCoefficients) -> GaitBounds:
    """The triangle-inequality bounds: |φ − β| ≤ Σ|A|, |φ̇| ≤ Σ|A|·2πf, |φ̈| ≤ Σ|A|(2πf)².

    They hold for every t, so a gait inside the limits by these bounds cannot leave them at any
    time; for one sine they are exact, and for K sines they add every peak as if all met."""
    amplitude = np.abs(c.amplitude)
    omega = c.angular_frequency
    reach = amplitude.sum(axis=1)
    return GaitBounds(
        lowest=c.offset - reach,
        highest=c.offset + reach,
        max_abs_position=np.abs(c.offset) + reach,
        max_abs_velocity=(amplitude * omega).sum(axis=1),
        max_abs_acceleration=(amplitude * omega**2).sum(axis=1),
    )


MAX_SAMPLED_PERIOD = 120.0  # s: longer periods keep the analytic bounds
SAMPLE_STEP = 1e-3  # s between the samples of one period (at most)
MAX_PERIOD_SAMPLES = 1 << 17
# Sines evaluated (samples × joints × K) at most: the robot's verify stays well under a second
# for any gait the schema allows; a gait that would need more keeps coarser samples.
MAX_SAMPLE_WORK = 5_000_000
_ROUNDING = 1e-9  # relative: covers the rounding of the sampled sums (≈1e-15 each)


def common_period(c: GaitCoefficients, max_period: float = MAX_SAMPLED_PERIOD) -> float | None:
    """The exact period of the gait (s), or None when it has none up to ``max_period``.

    Every float is a dyadic rational, so the frequencies of the moving sines have an exact
    greatest common divisor g (computed here in integers) and the gait repeats exactly every
    1/g s.  A gait whose frequencies are harmonics n·f0 of a short float f0 (as the studio's
    fits write them) has period 1/f0 / gcd(n); frequencies with no short common period (or
    none moving) give None."""
    moving = c.frequency_hz[(c.amplitude != 0.0) & (c.frequency_hz != 0.0)]
    if moving.size == 0:
        return None
    ratios = [Fraction(float(f)) for f in np.unique(np.abs(moving))]
    denominator = math.lcm(*(r.denominator for r in ratios))
    divisor = math.gcd(*(r.numerator * (denominator // r.denominator) for r in ratios))
    period = Fraction(denominator, divisor)
    return float(period) if period <= max_period else None


def _sampled_extrema(
    c: GaitCoefficients, period: float, samples: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(min φ, max φ, max |φ̇|, max |φ̈|) over ``samples`` instants k·period/samples."""
    n = c.n_joints
    low, high = np.full(n, np.inf), np.full(n, -np.inf)
    speed, accel = np.zeros(n), np.zeros(n)
    chunk = max(1, 4_000_000 // max(1, c.amplitude.size))  # bounded memory
    for start in range(0, samples, chunk):
        t = np.arange(start, min(samples, start + chunk), dtype=np.float64) * (period / samples)
        theta = c.angular_frequency[None, :, :] * t[:, None, None] + c.phase
        sin, cos = np.sin(theta), np.cos(theta)
        phi = c.offset + np.einsum("tjk,jk->tj", sin, c.amplitude)
        low, high = np.minimum(low, phi.min(axis=0)), np.maximum(high, phi.max(axis=0))
        velocity = np.einsum("tjk,jk->tj", cos, c.amplitude_rate)
        speed = np.maximum(speed, np.abs(velocity).max(axis=0))
        acceleration = np.einsum("tjk,jk->tj", sin, c.amplitude * c.angular_frequency**2)
        accel = np.maximum(accel, np.abs(acceleration).max(axis=0))
    return low, high, speed, accel


def gait_bounds(c: GaitCoefficients, step: float = SAMPLE_STEP) -> GaitBounds:
    """The proved bounds, as tight as one period's samples make them.

    For a gait with an exact period P (:func:`common_period`), sample one period at N instants
    h = P/N apart, N = ceil(P / ``step``) but at least 16 and at most ``MAX_PERIOD_SAMPLES``
    and ``MAX_SAMPLE_WORK`` / (joints × K) (fewer than 16 affordable: the analytic bounds).
    Every t is within h/2 of a sample (modulo P), so a function g with |g'| ≤ D satisfies
    |g(t)| ≤ max over the samples + D·h/2.  Acceleration uses the analytic jerk bound
    Σ|A|(2πf)³ as D, velocity the acceleration bound just proved, position the velocity
    bound; each result is the smaller of that and the analytic bound, so it is
    never looser than :func:`analytic_bounds`, and for K harmonics whose peaks do not meet it is
    close to the true maximum (which the analytic sum overstates).  Without a period: the
    analytic bounds."""
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a positive number of seconds, got {step}")
    analytic = analytic_bounds(c)
    period = common_period(c)
    if period is None:
        return analytic
    affordable = MAX_SAMPLE_WORK // max(1, c.amplitude.size)
    samples = min(MAX_PERIOD_SAMPLES, affordable, max(16, math.ceil(period / step)))
    if samples < 16:
        return analytic
    half = 0.5 * period / samples * (1.0 + 1e-9)  # the largest distance to a sample
    low, high, speed, accel = _sampled_extrema(c, period, samples)
    amplitude = np.abs(c.amplitude)
    jerk = (amplitude * c.angular_frequency**3).sum(axis=1)
    slack = _ROUNDING * (np.abs(c.offset) + amplitude.sum(axis=1) + 1.0)
    acceleration = np.minimum(
        analytic.max_abs_acceleration,
        accel + jerk * half + _ROUNDING * (analytic.max_abs_acceleration + 1.0),
    )
    velocity = np.minimum(
        analytic.max_abs_velocity,
        speed + acceleration * half + _ROUNDING * (analytic.max_abs_velocity + 1.0),
    )
    lowest = np.maximum(analytic.lowest, low - velocity * half - slack)
    highest = np.minimum(analytic.highest, high + velocity * half + slack)
    return GaitBounds(
        lowest=lowest,
        highest=highest,
        max_abs_position=np.maximum(np.abs(lowest), np.abs(highest)),
        max_abs_velocity=velocity,
        max_abs_acceleration=acceleration,
        period=period,
        samples=samples,
    )
