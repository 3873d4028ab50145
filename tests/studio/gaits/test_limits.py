"""Projection of a fit into the certified limits (studio.gaits.limits): never outside them;
the frequency grid it starts from (studio.gaits.periodic.commensurate)."""

from __future__ import annotations

import numpy as np
import pytest

from shared.gaiteval import GaitCoefficients, gait_bounds, positions
from shared.robot import load_robot
from studio.gaits.certify import acceleration_limits
from studio.gaits.fit import Fit, fit_fourier, fundamental_frequency
from studio.gaits.limits import ENVELOPE_HEADROOM, RATE_HEADROOM, project, scale_into_limits
from studio.gaits.periodic import commensurate

ROBOT = load_robot("seels")


def _too_fast(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A (time, joint) trajectory whose harmonics overshoot the rate limit and the envelope."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 12.0, 0.01)
    n = ROBOT.n_joints
    f0 = rng.uniform(0.4, 1.2)
    q = np.zeros((t.size, n))
    for j in range(n):
        for order in (1, 2, 3):
            q[:, j] += (
                rng.uniform(0.2, 1.2)
                / order
                * np.sin(2 * np.pi * order * f0 * t + rng.uniform(0, 2 * np.pi))
            )
        q[:, j] += rng.uniform(-0.5, 0.5)
    return t, q


def _within_limits(coefficients: GaitCoefficients) -> None:
    b = gait_bounds(coefficients)
    lower, upper = ROBOT.safe_position_limits()
    assert np.all(b.max_abs_velocity <= RATE_HEADROOM * ROBOT.velocity_limits() + 1e-12)
    assert np.all(b.max_abs_acceleration <= RATE_HEADROOM * acceleration_limits(ROBOT) + 1e-12)
    assert np.all(b.lowest >= lower + ENVELOPE_HEADROOM - 1e-12)
    assert np.all(b.highest <= upper - ENVELOPE_HEADROOM + 1e-12)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("method", ["scale", "constrained"])
@pytest.mark.parametrize("harmonic", [True, False])
def test_projection_never_leaves_the_limits(seed: int, method: str, harmonic: bool) -> None:
    t, q = _too_fast(seed)
    f0 = fundamental_frequency(t, q)
    fit = fit_fourier(t, q, 4, harmonic=harmonic, f0=f0)
    periods = 1 if harmonic else int((t[-1] - t[0]) * f0)
    fit = commensurate(fit, t, q, fit.fundamental_hz if harmonic else f0, periods)
    assert gait_bounds(fit.coefficients).period is not None  # commensurate: an exact period
    before = gait_bounds(fit.coefficients)
    assert np.any(before.max_abs_velocity > RATE_HEADROOM * ROBOT.velocity_limits())
    projected, scale, changed = project(fit.coefficients, ROBOT, t, q, method)  # type: ignore[arg-type]
    _within_limits(projected)
    if method == "scale":
        assert not changed.any() and np.any(scale < 1.0)


def test_constrained_projection_fits_the_data_at_least_as_well_as_scaling() -> None:
    t, q = _too_fast(7)
    f0 = fundamental_frequency(t, q)
    fit = commensurate(fit_fourier(t, q, 3, harmonic=True, f0=f0), t, q, f0, 1)
    scaled, _, _ = project(fit.coefficients, ROBOT, t, q, "scale")
    constrained, _, changed = project(fit.coefficients, ROBOT, t, q, "constrained")
    assert changed.any()
    rms = {
        name: float(np.sqrt(np.mean((q - positions(c, t)) ** 2)))
        for name, c in (("scale", scaled), ("constrained", constrained))
    }
    assert rms["constrained"] <= rms["scale"] + 1e-9


def test_a_fit_within_the_limits_is_untouched() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    n = ROBOT.n_joints
    q = 0.1 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(n))
    fit = commensurate(fit_fourier(t, q, 1, harmonic=True, f0=0.5), t, q, 0.5, 1)
    for method in ("scale", "constrained"):
        projected, scale, changed = project(fit.coefficients, ROBOT, t, q, method)  # type: ignore[arg-type]
        np.testing.assert_array_equal(projected.amplitude, fit.coefficients.amplitude)
        assert np.all(scale == 1.0) and not changed.any()
    np.testing.assert_array_equal(scale_into_limits(fit.coefficients, ROBOT)[1], 1.0)


def test_commensurate_refuses_bad_grids() -> None:
    t = np.arange(0.0, 4.0, 0.01)
    q = np.sin(t)[:, None]
    fit = Fit(fit_fourier(t, q, 1).coefficients, np.zeros(1), 0.16)
    with pytest.raises(ValueError, match="f0"):
        commensurate(fit, t, q, 0.0)
    with pytest.raises(ValueError, match="periods"):
        commensurate(fit, t, q, 0.16, 0)
