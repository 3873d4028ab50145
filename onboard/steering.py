"""Steering a periodic gait on heading: the shape a steering input acts through, and the slow
heading controller — pure functions and one small state machine, shared by the studio's steered
replay and (next) the executor, as ``onboard.schedule`` is.

Why: on flat isotropic ground an open-loop formula's heading is neutral — whatever its ramp-in
left, drifting with 0.025 rad of its coefficients or 10 % of the friction — so a formula cannot
hold a line.  A steering input ``u`` (dimensionless, ``|u| ≤ u_max``, ``|u̇| ≤ u_rate_max`` per
s) changes the set-points through a per-joint **amplitude taper**: each joint's oscillation
about its offset is scaled by ``1 + u·s_n``, with ``s_n`` running linearly from −1 at the head
to +1 at the tail on the bends and 0 on the twists (Locomotion Reduction, Xiao et al. 2015: a
steering law substituted into a basis gait).  Measured on the searched EELS formula it turns
the robot monotonically in ``u`` (−1.8 … +0.3 °/s for u = −0.2 … +0.2), where constant offsets
on the bends or twists turn it non-monotonically.

The controller closes one slow loop: the heading error averaged over one gait period (so the
gait's own wobble does not enter), PI with anti-windup (the integral stops while the output is
saturated), the output limited to ``±u_max`` and its rate to ``u_rate_max``.  Units: rad, s.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def wrap_angle(angle: float) -> float:
    """``angle`` in [−π, π) rad."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def amplitude_taper(kinds: Sequence[str]) -> FloatArray:
    """Per joint, the taper ``s_n``: linear from −1 (first bend) to +1 (last bend), 0 on every
    twist; (joint,).  A chain with one bend gets 0 there (no taper to lean on)."""
    kinds = list(kinds)
    bends = [j for j, kind in enumerate(kinds) if kind == "bend"]
    weights = np.zeros(len(kinds))
    if len(bends) > 1:
        weights[bends] = np.linspace(-1.0, 1.0, len(bends))
    return weights


def steer_targets(
    phi: FloatArray,
    phi_dot: FloatArray,
    offset: FloatArray,
    taper: FloatArray,
    u: float,
    u_dot: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """The gait's set-point and rate (joint,) under steering input ``u`` (rate ``u_dot``, 1/s):
    ``β + (1 + u·s)(φ − β)`` and its time derivative.  ``offset`` is β, each joint's DC term."""
    gain = 1.0 + u * taper
    swing = phi - offset
    return offset + gain * swing, gain * phi_dot + u_dot * taper * swing


@dataclass(frozen=True)
class SteeringGains:
    """The heading controller's settings."""

    kp: float  # u per rad of period-averaged heading error
    ki: float  # u per rad·s of integrated error
    u_max: float  # |u| bound (the certified envelope)
    u_rate_max: float  # |u̇| bound, 1/s
    period: float  # s: the gait period the error is averaged over

    def __post_init__(self) -> None:
        values = (self.kp, self.ki, self.u_max, self.u_rate_max, self.period)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise ValueError(f"steering gains must be finite and ≥ 0, got {self}")
        if self.period <= 0 or self.u_rate_max <= 0:
            raise ValueError("steering period and u_rate_max must be positive")


@dataclass
class HeadingController:
    """Period-averaged heading error → u, PI with anti-windup, limited in value and rate.

    Call :meth:`update` once per command cycle with the heading error (reference − measured,
    rad, wrapped) and the cycle's dt; it returns (u, u̇)."""

    gains: SteeringGains
    u: float = 0.0
    integral: float = 0.0  # rad·s
    _window: deque[float] = field(default_factory=deque)
    _sum: float = 0.0

    def update(self, error: float, dt: float) -> tuple[float, float]:
        g = self.gains
        self._window.append(error)
        self._sum += error
        if len(self._window) > max(1, round(g.period / dt)):
            self._sum -= self._window.popleft()
        mean = self._sum / len(self._window)
        wanted = g.kp * mean + g.ki * self.integral
        saturated = abs(wanted) >= g.u_max and math.copysign(1.0, wanted) == math.copysign(
            1.0, mean
        )
        if not saturated:  # anti-windup: no integration while pushing against the limit
            self.integral += mean * dt
        wanted = max(-g.u_max, min(g.u_max, g.kp * mean + g.ki * self.integral))
        step = max(-g.u_rate_max * dt, min(g.u_rate_max * dt, wanted - self.u))
        self.u += step
        return self.u, step / dt
