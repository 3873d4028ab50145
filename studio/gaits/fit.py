"""Distil a recorded trajectory into a small formula (paper section 3.2): fourier or serpentoid.

Input: uniformly sampled joint trajectories ``q`` (time, joint), rad, at times ``t`` (s).

* **Periodic part.**  The shared fundamental f0 is the peak of the joints' summed power spectrum
  (mean and linear trend removed, Hann window, zero padding, parabolic interpolation), polished
  by least squares on a harmonic model.  The start-up transient ends where the trajectory
  starts repeating itself one period later (:func:`periodic_start`); only the rest is fitted.
* **fourier** (eq. 8 plus a DC term), per joint K sines.  ``independent`` (default): greedy
  — the strongest peak of the residual's spectrum, then a variable-projection least-squares
  polish of every frequency found so far (amplitudes and phases are linear given the
  frequencies), K times.  ``harmonic``: one fundamental shared by every joint, each joint keeping
  its K strongest harmonics of it — the form a periodic gait deserves.
* **serpentoid** (eq. 9): φ_n = A_n sin(ω_s n + ω_t t + δ_n) + β_n by
  ``scipy.optimize.curve_fit``, ω_t shared, bounded, multi-start from the harmonic of the FFT's
  f0 that one sine per joint fits best (:func:`dominant_harmonic`).  δ_n absorbs
  any choice of ω_s, so ω_s is set to the mean phase step between neighbouring joints (the wave's
  readable spatial frequency) and held.

Every fit returns its residual RMS per joint against the data it was fitted on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.gaiteval import GaitCoefficients
from studio.errors import FitError
from studio.extras import require

FloatArray = npt.NDArray[np.float64]
TWO_PI = 2.0 * math.pi
_PAD = 8  # zero padding factor of the spectra: bins 8× finer before interpolation


@dataclass(frozen=True)
class Fit:
    """A fitted gait as arrays, in the time of the data it was fitted on."""

    coefficients: GaitCoefficients
    residual_rms: FloatArray  # (joint,) rad
    fundamental_hz: float
    omega_s: float | None = None  # serpentoid only: rad per joint index

    def shifted(self, tau: float) -> Fit:
        """The same motion with time origin moved to ``tau``: new φ(t) = old φ(t + τ), phases
        within [0, 2π).  A shift by 0 is this fit itself (re-wrapping its phases would move
        them by rounding, and contact replays amplify that)."""
        if tau == 0.0:
            return self
        c = self.coefficients
        phase = np.mod(c.phase + TWO_PI * c.frequency_hz * tau, TWO_PI)
        return Fit(
            GaitCoefficients(c.offset, c.amplitude, c.frequency_hz, phase),
            self.residual_rms,
            self.fundamental_hz,
            self.omega_s,
        )


def _check(t: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or t.ndim != 1 or q.shape[0] != t.shape[0]:
        raise ValueError(f"need t (time,) and q (time, joint); got {t.shape} and {q.shape}")
    if t.size < 16:
        raise FitError(f"{t.size} samples: too few to fit a gait")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise FitError("the trajectory holds NaN or inf")
    steps = np.diff(t)
    if np.any(steps <= 0) or np.ptp(steps) > 1e-6 * max(1.0, float(steps.mean())):
        raise FitError("samples must be uniform in time")
    return t, q


def _spectrum(t: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Power of ``y`` (time, ...) per frequency, detrended and Hann-windowed, summed over the
    trailing axes; returns (frequencies Hz, power)."""
    n = t.size
    dt = float(t[1] - t[0])
    basis = np.stack([np.ones(n), t - t.mean()], axis=1)
    trend, *_ = np.linalg.lstsq(basis, y, rcond=None)
    detrended = (y - basis @ trend) * np.hanning(n).reshape((n,) + (1,) * (y.ndim - 1))
    power = np.abs(np.fft.rfft(detrended, n=_PAD * n, axis=0)) ** 2
    power = power.reshape(power.shape[0], -1).sum(axis=1)
    # numpy's stubs widen rfftfreq and lstsq to floating[Any]: they are float64 here.
    return np.fft.rfftfreq(_PAD * n, dt).astype(np.float64, copy=False), power


def _peak(freqs: FloatArray, power: FloatArray, low_hz: float) -> float:
    """The strongest peak above ``low_hz``, refined by a parabola through log power."""
    usable = np.flatnonzero(freqs > low_hz)
    if usable.size < 3:
        return float(freqs[-1])
    i = int(usable[np.argmax(power[usable])])
    if 0 < i < power.size - 1:
        a, b, c = np.log(power[i - 1 : i + 2] + 1e-300)
        denominator = a - 2 * b + c
        offset = 0.5 * (a - c) / denominator if denominator < 0 else 0.0
        return float(freqs[i] + offset * (freqs[1] - freqs[0]))
    return float(freqs[i])


def _design(t: FloatArray, freqs: FloatArray) -> FloatArray:
    """[1, sin 2πf_k t, cos 2πf_k t ...] columns, (time, 1 + 2K)."""
    arg = TWO_PI * t[:, None] * freqs[None, :]
    return np.concatenate([np.ones((t.size, 1)), np.sin(arg), np.cos(arg)], axis=1)


def _linear(t: FloatArray, y: FloatArray, freqs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Least-squares offset, sine and cosine weights for fixed frequencies; (weights, residual).
    ``y`` may be (time,) or (time, joint)."""
    design = _design(t, freqs)
    weights = np.linalg.lstsq(design, y, rcond=None)[0].astype(np.float64, copy=False)
    return weights, y - design @ weights


def _as_sines(weights: FloatArray, k: int) -> tuple[float, FloatArray, FloatArray]:
    """(offset, amplitudes, phases) of b sin + c cos = A sin(· + δ)."""
    b, c = weights[1 : 1 + k], weights[1 + k : 1 + 2 * k]
    return float(weights[0]), np.hypot(b, c), np.arctan2(c, b)


def repeat_error(t: FloatArray, q: FloatArray, period: float) -> FloatArray:
    """RMS over joints of q(t + period) − q(t), for every t with t + period inside the data."""
    later = t + period
    inside = later <= t[-1]
    shifted = np.stack([np.interp(later[inside], t, q[:, j]) for j in range(q.shape[1])], 1)
    result: FloatArray = np.sqrt(np.mean((shifted - q[inside]) ** 2, axis=1))
    return result


def fundamental_frequency(t: FloatArray, q: FloatArray, harmonics: int = 4) -> float:
    """The frequency every joint shares (Hz).

    The summed spectrum's peak may be a harmonic (a twist joint of a universal-joint wave moves
    at twice the bend frequency), so the candidates are the peak divided by 1, 2, 3, and the
    fundamental is the highest candidate whose period repeats the trajectory nearly as well as
    the best one (the later half of the data, where start-up is over).  Then a least-squares
    polish of a ``harmonics``-term harmonic model on all joints at once."""
    t, q = _check(t, q)
    freqs, power = _spectrum(t, q)
    span = float(t[-1] - t[0])
    peak = _peak(freqs, power, low_hz=1.5 / span)
    half = t.size // 2
    candidates = [peak / m for m in (1, 2, 3) if 2.0 / (peak / m) <= t[-1] - t[half]]
    if len(candidates) > 1:
        errors = [float(repeat_error(t[half:], q[half:], 1.0 / f).mean()) for f in candidates]
        best = min(errors)
        guess = next(f for f, e in zip(candidates, errors, strict=True) if e <= 1.5 * best + 1e-6)
    else:
        guess = peak
    optimize = require("scipy.optimize")
    orders = np.arange(1, harmonics + 1, dtype=np.float64)
    nyquist = 0.5 / float(t[1] - t[0])

    def cost(f0: float) -> float:
        _, residual = _linear(t, q, f0 * orders[f0 * orders < nyquist])
        return float(np.sum(residual**2))

    width = 1.0 / span
    result = optimize.minimize_scalar(
        cost,
        bounds=(max(guess - width, 0.5 * guess), guess + width),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return float(result.x)


def periodic_start(t: FloatArray, q: FloatArray, f0: float, tolerance: float = 3.0) -> int:
    """Index where the start-up transient ends: from there on the trajectory repeats itself a
    period later to within ``tolerance`` × its late-rollout repeat error (or 0.02 rad), for at
    least two periods.  At most half the samples are dropped."""
    t, q = _check(t, q)
    period = 1.0 / f0
    if (t + period <= t[-1]).sum() < 4:
        return 0
    error = repeat_error(t, q, period)
    steady = float(np.median(error[error.size // 2 :]))
    threshold = max(tolerance * steady, 0.02)
    window = max(1, round(2 * period / float(t[1] - t[0])))
    above = error > threshold
    limit = t.size // 2
    for start in range(min(limit, error.size) + 1):
        if not above[start : start + window].any():
            return start
    return limit


def fit_fourier(
    t: FloatArray,
    q: FloatArray,
    k: int,
    harmonic: bool = False,
    f0: float | None = None,
    refine: bool = True,
) -> Fit:
    """K sines per joint (see the module text for the two modes).  ``refine`` (independent
    mode): each frequency found by a bounded search around its spectral peak, then all of them
    together by nonlinear least squares; without it, the peaks themselves (the paper's top-K
    FFT components), which is K spectra per joint instead of O(K²) fits — what to take when the
    frequencies are snapped onto the FFT grid afterwards anyway
    (``studio.gaits.periodic.commensurate``)."""
    if not 1 <= k <= 256:
        raise FitError(f"K is 1..256, got {k}")
    t, q = _check(t, q)
    f0 = fundamental_frequency(t, q) if f0 is None else f0
    return _harmonic(t, q, k, f0) if harmonic else _independent(t, q, k, refine)


def _pack(
    offsets: list[float],
    amplitudes: list[FloatArray],
    freqs: list[FloatArray],
    phases: list[FloatArray],
) -> GaitCoefficients:
    width = max(len(a) for a in amplitudes)

    def pad(rows: list[FloatArray]) -> FloatArray:
        return np.array([np.pad(r, (0, width - len(r))) for r in rows])

    return GaitCoefficients(np.array(offsets), pad(amplitudes), pad(freqs), pad(phases))


def _independent(t: FloatArray, q: FloatArray, k: int, refine: bool = True) -> Fit:
    optimize = require("scipy.optimize")
    span = float(t[-1] - t[0])
    nyquist = 0.5 / float(t[1] - t[0])
    # A component must complete two cycles in the data: slower ones are drift, and a sine
    # fitted to drift swings far outside the data once the gait runs longer than the rollout.
    low = 2.0 / span
    frequencies = []
    for j in range(q.shape[1]):
        y = q[:, j]
        freqs = np.zeros(0)
        residual = y - y.mean()
        for _ in range(k):
            spectrum_f, power = _spectrum(t, residual)
            guess = _peak(spectrum_f, power, low_hz=low)

            def cost(f: float, freqs: FloatArray = freqs, y: FloatArray = y) -> float:
                return float(np.sum(_linear(t, y, np.append(freqs, f))[1] ** 2))

            # The new frequency alone, within a spectral bin of its peak (cheap, 1-D) ...
            # (a peak's parabolic refinement can land just outside [low, nyquist])
            guess = min(max(guess, low), nyquist)
            bounds = (max(guess - 1.0 / span, low), min(guess + 1.0 / span, nyquist))
            found = (
                optimize.minimize_scalar(
                    cost, bounds=bounds, method="bounded", options={"xatol": 1e-10}
                ).x
                if refine and bounds[0] < bounds[1]
                else guess
            )
            freqs = np.append(freqs, found)
            residual = _linear(t, y, freqs)[1]

        if refine:
            # ... then every frequency together: amplitudes and phases are linear given them.
            def residuals(f: FloatArray, y: FloatArray = y) -> FloatArray:
                return _linear(t, y, f)[1]

            freqs = optimize.least_squares(
                residuals,
                freqs,
                bounds=(np.full(freqs.size, low), np.full(freqs.size, nyquist)),
                x_scale=1.0 / span,
                max_nfev=20,
            ).x
        frequencies.append(freqs)
    fit = _fit_at(t, q, frequencies, fundamental_hz=0.0)
    c = fit.coefficients
    fundamental = float(np.median(c.frequency_hz[np.arange(c.n_joints), c.amplitude.argmax(1)]))
    return Fit(c, fit.residual_rms, fundamental)


def _fit_at(
    t: FloatArray, q: FloatArray, frequencies: list[FloatArray], fundamental_hz: float
) -> Fit:
    """Linear least squares of every joint at its given frequencies (the same count each)."""
    offsets, amplitudes, phases, rms = [], [], [], []
    for j, freqs in enumerate(frequencies):
        weights, residual = _linear(t, q[:, j], freqs)
        offset, amplitude, phase = _as_sines(weights, freqs.size)
        offsets.append(offset)
        amplitudes.append(amplitude)
        phases.append(phase)
        rms.append(float(np.sqrt(np.mean(residual**2))))
    return Fit(_pack(offsets, amplitudes, frequencies, phases), np.array(rms), fundamental_hz)


def _harmonic_choice(t: FloatArray, q: FloatArray, k: int, f0: float) -> list[FloatArray]:
    """Per joint, the orders of its K strongest harmonics of f0 (below Nyquist)."""
    nyquist = 0.5 / float(t[1] - t[0])
    available = max(1, int(nyquist / f0 - 1e-9))
    orders = np.arange(1, min(available, max(4 * k, 16)) + 1, dtype=np.float64)
    weights, _ = _linear(t, q, f0 * orders)
    n = orders.size
    strength = np.hypot(weights[1 : 1 + n], weights[1 + n : 1 + 2 * n])  # (order, joint)
    return [np.sort(orders[np.argsort(-strength[:, j])[:k]]) for j in range(q.shape[1])]


def _harmonic(t: FloatArray, q: FloatArray, k: int, f0: float) -> Fit:
    optimize = require("scipy.optimize")
    choice = _harmonic_choice(t, q, k, f0)

    def cost(f: float) -> float:
        return sum(
            float(np.sum(_linear(t, q[:, j], f * choice[j])[1] ** 2)) for j in range(q.shape[1])
        )

    width = 0.02 * f0
    f0 = float(
        optimize.minimize_scalar(
            cost, bounds=(f0 - width, f0 + width), method="bounded", options={"xatol": 1e-10}
        ).x
    )
    return _fit_at(t, q, [f0 * orders for orders in choice], f0)


def _circular_mean(angles: FloatArray) -> float:
    return float(np.angle(np.mean(np.exp(1j * angles))))


def dominant_harmonic(t: FloatArray, q: FloatArray, f0: float, harmonics: int = 3) -> float:
    """The harmonic m·f0 (m = 1 … ``harmonics``) whose one sine per joint leaves the least
    residual: eq. 9 has one temporal frequency, and a gait's strongest motion need not be at
    its fundamental (a universal-joint twist repeats every half period of the wave)."""
    costs = [
        float(np.sum(_linear(t, q, np.array([m * f0]))[1] ** 2)) for m in range(1, harmonics + 1)
    ]
    return f0 * (1 + int(np.argmin(costs)))


def fit_serpentoid(t: FloatArray, q: FloatArray, f0: float | None = None, starts: int = 5) -> Fit:
    """Paper eq. 9 by bounded, multi-start ``curve_fit`` (see the module text)."""
    optimize = require("scipy.optimize")
    t, q = _check(t, q)
    f0 = fundamental_frequency(t, q) if f0 is None else f0
    f0 = dominant_harmonic(t, q, f0)
    n_joints = q.shape[1]
    index = np.arange(n_joints, dtype=np.float64)
    best: tuple[float, FloatArray, float] | None = None
    omega0 = TWO_PI * f0
    for start in np.linspace(0.95, 1.05, starts) if starts > 1 else [1.0]:
        omega_init = omega0 * start
        weights, _ = _linear(t, q, np.array([omega_init / TWO_PI]))
        offset, amplitude, phase = (
            weights[0],
            np.hypot(weights[1], weights[2]),
            np.arctan2(weights[2], weights[1]),
        )
        omega_s = _circular_mean(np.diff(phase)) if n_joints > 1 else 0.0
        delta = np.angle(np.exp(1j * (phase - omega_s * index)))

        def model(time: FloatArray, *p: float, omega_s: float = omega_s) -> FloatArray:
            omega_t = p[0]
            a = np.asarray(p[1 : 1 + n_joints])
            beta = np.asarray(p[1 + n_joints : 1 + 2 * n_joints])
            d = np.asarray(p[1 + 2 * n_joints :])
            out: FloatArray = a * np.sin(omega_s * index + omega_t * time[:, None] + d) + beta
            return out.ravel()

        p0 = np.concatenate([[omega_init], amplitude, offset, delta])
        lower = np.concatenate(
            [
                [0.8 * omega0],
                np.zeros(n_joints),
                np.full(n_joints, -np.inf),
                np.full(n_joints, -2 * np.pi),
            ]
        )
        upper = np.concatenate(
            [
                [1.2 * omega0],
                np.full(n_joints, np.inf),
                np.full(n_joints, np.inf),
                np.full(n_joints, 2 * np.pi),
            ]
        )
        p0 = np.clip(p0, lower + 1e-9, upper - 1e-9)
        try:
            params, _ = optimize.curve_fit(model, t, q.ravel(), p0=p0, bounds=(lower, upper))
        except RuntimeError:  # no convergence from this start
            continue
        cost = float(np.sum((model(t, *params) - q.ravel()) ** 2))
        if best is None or cost < best[0]:
            best = (cost, params, omega_s)
    if best is None:
        raise FitError("serpentoid fit did not converge from any start")
    _, params, omega_s = best
    omega_t = float(params[0])
    amplitude = params[1 : 1 + n_joints]
    offset = params[1 + n_joints : 1 + 2 * n_joints]
    delta = np.mod(params[1 + 2 * n_joints :], TWO_PI)
    residual = q - (amplitude * np.sin(omega_s * index + omega_t * t[:, None] + delta) + offset)
    coefficients = GaitCoefficients(
        offset,
        amplitude[:, None],
        np.full((n_joints, 1), omega_t / TWO_PI),
        np.mod(omega_s * index + delta, TWO_PI)[:, None],
    )
    return Fit(
        coefficients, np.sqrt(np.mean(residual**2, axis=0)), omega_t / TWO_PI, omega_s=omega_s
    )


def serpentoid_terms(fit: Fit) -> tuple[float, float, FloatArray, FloatArray, FloatArray]:
    """(ω_t, ω_s, A_n, β_n, δ_n) of a serpentoid fit, δ_n in [0, 2π)."""
    if fit.omega_s is None:
        raise ValueError("not a serpentoid fit")
    c = fit.coefficients
    index = np.arange(c.n_joints, dtype=np.float64)
    delta = np.mod(c.phase[:, 0] - fit.omega_s * index, TWO_PI)
    return TWO_PI * float(c.frequency_hz[0, 0]), fit.omega_s, c.amplitude[:, 0], c.offset, delta
