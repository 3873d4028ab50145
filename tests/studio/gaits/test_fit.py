"""studio.gaits.fit: known sums of sines and serpentoids are recovered; the transient is found."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shared.gaiteval import positions
from studio.gaits.fit import (
    dominant_harmonic,
    fit_fourier,
    fit_serpentoid,
    fundamental_frequency,
    periodic_start,
    serpentoid_terms,
)

T = np.arange(0.0, 20.0, 0.01)


def _sines(
    freqs: np.ndarray, amps: np.ndarray, phases: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    arg = 2 * math.pi * freqs[None, :, :] * T[:, None, None] + phases[None]
    return offsets + (amps[None] * np.sin(arg)).sum(axis=2)


def test_fourier_recovers_off_bin_frequencies() -> None:
    rng = np.random.default_rng(1)
    # 20 s of data: FFT bins are 0.05 Hz apart; every frequency here sits between bins.
    freqs = np.array([[0.513, 1.537, 0.271], [0.513, 1.026, 2.207]])
    amps = np.array([[0.8, 0.3, 0.1], [0.5, 0.2, 0.05]])
    phases = rng.uniform(0, 2 * math.pi, (2, 3))
    q = _sines(freqs, amps, phases, np.array([0.1, -0.2]))
    fit = fit_fourier(T, q, 3)
    c = fit.coefficients
    for j in range(2):
        order = np.argsort(freqs[j])
        got = np.argsort(c.frequency_hz[j])
        np.testing.assert_allclose(c.frequency_hz[j, got], freqs[j, order], atol=1e-6)
        np.testing.assert_allclose(c.amplitude[j, got], amps[j, order], atol=1e-6)
    np.testing.assert_allclose(c.offset, [0.1, -0.2], atol=1e-6)
    assert fit.residual_rms.max() < 1e-6
    np.testing.assert_allclose(positions(c, T), q, atol=1e-5)


def test_harmonic_fit_shares_one_fundamental() -> None:
    f0 = 0.4731
    freqs = np.array([[f0, 2 * f0, 3 * f0], [f0, 3 * f0, 5 * f0]])
    amps = np.array([[0.6, 0.2, 0.05], [0.4, 0.1, 0.02]])
    q = _sines(freqs, amps, np.zeros((2, 3)) + 0.3, np.zeros(2))
    fit = fit_fourier(T, q, 3, harmonic=True)
    assert fit.fundamental_hz == pytest.approx(f0, abs=1e-6)
    ratios = fit.coefficients.frequency_hz / fit.fundamental_hz
    np.testing.assert_allclose(ratios, np.round(ratios), atol=1e-9)
    assert fit.residual_rms.max() < 1e-6


def test_fundamental_is_not_a_harmonic() -> None:
    # The second joint's strong 2nd harmonic dominates the summed spectrum; the shared period
    # is still 1 / 0.37 s.
    q = np.stack([0.2 * np.sin(2 * math.pi * 0.37 * T), 1.0 * np.sin(2 * math.pi * 0.74 * T)], 1)
    assert fundamental_frequency(T, q) == pytest.approx(0.37, abs=1e-4)


def test_serpentoid_takes_the_harmonic_that_carries_the_motion() -> None:
    # A travelling wave at 2·f0 with a weak f0 component on every joint: the fundamental is f0,
    # but eq. 9's single frequency must be 2·f0 (as a universal joint's twist is).
    n = np.arange(6)
    f0 = 0.5
    wave = 0.6 * np.sin(0.7 * n + 2 * math.pi * 2 * f0 * T[:, None])
    q = wave + 0.1 * np.sin(2 * math.pi * f0 * T[:, None] + n)
    assert fundamental_frequency(T, q) == pytest.approx(f0, abs=1e-3)
    assert dominant_harmonic(T, q, f0) == pytest.approx(2 * f0)
    fit = fit_serpentoid(T, q)
    assert fit.fundamental_hz == pytest.approx(2 * f0, abs=1e-3)
    assert fit.residual_rms.max() < 0.08  # what is left is the weak f0 component (0.071 RMS)


def test_serpentoid_recovered_from_noisy_data() -> None:
    rng = np.random.default_rng(2)
    n = np.arange(8)
    omega_t, omega_s = 2 * math.pi * 0.47, 0.6
    amplitude = rng.uniform(0.3, 0.9, 8)
    offset = rng.uniform(-0.1, 0.1, 8)
    delta = rng.uniform(0, 2 * math.pi, 8)
    clean = amplitude * np.sin(omega_s * n + omega_t * T[:, None] + delta) + offset
    q = clean + 0.02 * rng.standard_normal(clean.shape)
    fit = fit_serpentoid(T, q)
    w_t, w_s, a, b, d = serpentoid_terms(fit)
    assert w_t == pytest.approx(omega_t, rel=1e-4)
    np.testing.assert_allclose(a, amplitude, atol=5e-3)
    np.testing.assert_allclose(b, offset, atol=5e-3)
    wave = np.angle(np.exp(1j * ((w_s * n + d) - (omega_s * n + delta))))
    np.testing.assert_allclose(wave, 0.0, atol=1e-2)
    np.testing.assert_allclose(fit.residual_rms, 0.02, rtol=0.1)  # the noise, no more


def test_periodic_start_drops_the_transient() -> None:
    gait = np.sin(2 * math.pi * 0.5 * T)[:, None] * np.ones((1, 3))
    transient = np.where(T < 4.0, 0.8 * np.exp(-T) * np.cos(7 * T), 0.0)[:, None]
    start = periodic_start(T, gait + transient, 0.5)
    assert 3.0 <= T[start] <= 4.5


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="uniform"):
        fit_fourier(np.array([0, 1, 3, *range(4, 20)], dtype=float), np.zeros((19, 1)), 1)
    with pytest.raises(ValueError, match="NaN"):
        fit_fourier(T, np.full((T.size, 1), np.nan), 1)
    with pytest.raises(ValueError, match="K is"):
        fit_fourier(T, np.zeros((T.size, 1)), 0)


def test_top_k_without_refinement_finds_on_bin_components() -> None:
    t = np.arange(0.0, 20.0, 0.01)
    truth = [(0.8, 0.5, 0.3), (0.25, 1.5, 1.1), (0.1, 2.25, -0.4)]  # amplitude, Hz, phase
    y = 0.05 + sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in truth)
    q = np.column_stack([y, 0.5 * y])
    fit = fit_fourier(t, q, 3, refine=False)
    c = fit.coefficients
    for j, scale in ((0, 1.0), (1, 0.5)):
        order = np.argsort(-c.amplitude[j])
        np.testing.assert_allclose(c.frequency_hz[j][order], [0.5, 1.5, 2.25], atol=2e-3)
        np.testing.assert_allclose(
            c.amplitude[j][order], scale * np.array([0.8, 0.25, 0.1]), rtol=0.02
        )
    assert fit.residual_rms.max() < 0.01
