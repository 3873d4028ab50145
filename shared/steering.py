"""How a steering input changes a gait's set-points, and the bounds that hold for every
admissible steering — pure numpy, shared by certification, the studio's replay and the executor
(as ``shared.gaiteval`` is for the formula itself).

A gait file's steering block (schema v2, :class:`~shared.gaitfile.Steering`) declares how u
acts on each joint n: its offset moves by u·o_n (``offset_taper``; on the bends, the biased
gait of Bing et al. 2017 that turns a snake), and its swing about the offset β_n is scaled by an
**amplitude taper** gain

    g_n(u) = 1 + u·p_n  (u ≥ 0),   1 + u·m_n  (u < 0)

with ``p`` = ``taper_positive``, ``m`` = ``taper_negative`` (one taper for both signs is the
symmetric taper of Locomotion Reduction, Xiao et al. 2015; a taper whose gain never exceeds 1
needs no rate headroom in the gait).  The steered set-point is
φ_n = β_n + u(t)·o_n + g_n(u(t))·(φ⁰_n(t) − β_n).

The input is admissible when |u| ≤ u_max, |u̇| ≤ u_rate_max and |ü| ≤ u_accel_max.
:class:`InputShaper` makes any request admissible.  :func:`steered_bounds` proves the bounds of
φ, φ̇ and φ̈ over every admissible u(t), from the unsteered gait's bounds (triangle inequality, per
joint; s = φ⁰ − β has range [s_lo, s_hi] and |s| ≤ S; g ∈ [g_lo, g_hi]; |ġ| ≤ u̇·T with T the
larger taper magnitude):

* position: β + min(g_lo·s_lo, g_hi·s_lo) − u_max·|o| … β + max(g_lo·s_hi, g_hi·s_hi) + u_max·|o|;
* velocity: φ̇ = u̇·o + g·φ̇⁰ + ġ·s, so |φ̇| ≤ u̇·|o| + g_hi·V + u̇·T·S;
* acceleration: φ̈ = ü·o + g·φ̈⁰ + 2ġ·φ̇⁰ + g̈·s, so
  |φ̈| ≤ ü·|o| + g_hi·A + 2u̇·T·V + ü·T·S, plus, where the two
  tapers differ, the kink of g at u = 0: crossing zero at rate u̇ changes ġ by u̇·|p − m| at once,
  a step in φ̇ of at most u̇·|p − m|·S, which the sampled set-points take within one command
  period dt (the term u̇·|p − m|·S / dt).  The acceleration bound is therefore one of the
  set-points as the executor samples them, at its command rate.

Units: rad, rad/s, rad/s², s; u is dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from shared.gaiteval import GaitBounds, coefficients, gait_bounds
from shared.gaitfile import GaitFile, Steering

FloatArray = npt.NDArray[np.float64]


def wrap_angle(angle: float) -> float:
    """``angle`` in [−π, π) rad."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class TaperShape:
    """The per-joint tapers of a steering block, as arrays (joint,)."""

    positive: FloatArray
    negative: FloatArray
    offset: FloatArray
    # Offsets alone (the default family) steer in two array operations a cycle.
    offsets_only: bool = field(init=False)

    def __post_init__(self) -> None:
        amplitude = bool(np.any(self.positive) or np.any(self.negative))
        object.__setattr__(self, "offsets_only", not amplitude)

    @classmethod
    def of(cls, steering: Steering) -> TaperShape:
        return cls(
            np.asarray(steering.taper_positive, dtype=np.float64),
            np.asarray(steering.taper_negative, dtype=np.float64),
            np.asarray(steering.offset_taper, dtype=np.float64),
        )

    def taper(self, u: float) -> FloatArray:
        """dg/du at ``u`` (the taper of u's sign), (joint,)."""
        return self.positive if u >= 0.0 else self.negative

    def targets(
        self, phi: FloatArray, phi_dot: FloatArray, offset: FloatArray, u: float, u_dot: float
    ) -> tuple[FloatArray, FloatArray]:
        """The steered set-point and its rate (joint,): β + u·o + g(u)(φ − β) and
        u̇·o + g(u)·φ̇ + u̇·g'(u)·(φ − β), for the gait at (φ, φ̇) with offsets β."""
        if self.offsets_only:  # u̇ = 0 on most cycles (the shaper at rest on its request)
            return phi + u * self.offset, (phi_dot + u_dot * self.offset if u_dot else phi_dot)
        taper = self.taper(u)
        gain = 1.0 + u * taper
        swing = phi - offset
        return (
            offset + u * self.offset + gain * swing,
            u_dot * self.offset + gain * phi_dot + u_dot * taper * swing,
        )


def symmetric_bend_taper(kinds: list[str] | tuple[str, ...]) -> FloatArray:
    """Per joint, a taper linear from −1 (first bend) to +1 (last bend), 0 on every twist,
    (joint,); a chain with one bend gets 0 there (no taper to lean on)."""
    bends = [j for j, kind in enumerate(kinds) if kind == "bend"]
    weights = np.zeros(len(kinds))
    if len(bends) > 1:
        weights[bends] = np.linspace(-1.0, 1.0, len(bends))
    return weights


def steered_bounds(
    bounds: GaitBounds, offset: FloatArray, steering: Steering, dt: float
) -> GaitBounds:
    """Bounds of the steered set-points over every admissible u(t) (module docstring), from the
    unsteered gait's ``bounds`` and offsets β (joint,), at the command period ``dt`` s."""
    shape = TaperShape.of(steering)
    p, m, o = shape.positive, shape.negative, np.abs(shape.offset)
    u_max, rate, accel = steering.u_max, steering.u_rate_max, steering.u_accel_max
    g_lo = np.minimum.reduce([np.ones_like(p), 1.0 + u_max * p, 1.0 - u_max * m])
    g_hi = np.maximum.reduce([np.ones_like(p), 1.0 + u_max * p, 1.0 - u_max * m])
    s_lo, s_hi = bounds.lowest - offset, bounds.highest - offset
    reach = np.maximum(np.abs(s_lo), np.abs(s_hi))
    taper = np.maximum(np.abs(p), np.abs(m))
    lowest = offset + np.minimum(g_lo * s_lo, g_hi * s_lo) - u_max * o
    highest = offset + np.maximum(g_lo * s_hi, g_hi * s_hi) + u_max * o
    velocity = rate * o + g_hi * bounds.max_abs_velocity + rate * taper * reach
    acceleration = (
        accel * o
        + g_hi * bounds.max_abs_acceleration
        + 2.0 * rate * taper * bounds.max_abs_velocity
        + accel * taper * reach
        + rate * np.abs(p - m) * reach / dt
    )
    return GaitBounds(
        lowest=lowest,
        highest=highest,
        max_abs_position=np.maximum(np.abs(lowest), np.abs(highest)),
        max_abs_velocity=velocity,
        max_abs_acceleration=acceleration,
        period=bounds.period,
        samples=bounds.samples,
    )


@dataclass
class InputShaper:
    """Turns a requested u into an admissible one, cycle by cycle: |u| ≤ ``u_max``,
    |u̇| ≤ ``rate_max``, |ü| ≤ ``accel_max``.  It approaches a request as fast as the limits
    allow and without overshoot (the rate toward it is at most √(2·accel·distance), so it can
    always brake in time), and it ends at rest at the request."""

    u_max: float
    rate_max: float
    accel_max: float
    u: float = 0.0
    u_dot: float = 0.0

    @classmethod
    def of(cls, steering: Steering) -> InputShaper:
        return cls(steering.u_max, steering.u_rate_max, steering.u_accel_max)

    def step(self, request: float, dt: float) -> tuple[float, float]:
        """Advance one cycle of ``dt`` s toward ``request``; returns (u, u̇), u̇ being the
        change of u over this cycle divided by dt (what the set-points see)."""
        a = self.accel_max
        # A request at the bound is approached to within a·dt² of it: the discrete approach
        # below may pass its target by that much, never the bound.
        edge = self.u_max - a * dt * dt
        target = max(-edge, min(edge, request))
        gap = target - self.u
        if gap == 0.0 and self.u_dot == 0.0:  # at rest on the request: what the law below gives
            return self.u, 0.0
        # The fastest rate from which the gap can still be closed braking at a, in whole
        # cycles: v²/(2a) + v·dt/2 ≤ |gap| (the discrete braking distance).
        half = a * dt / 2.0
        brake = -half + math.sqrt(half * half + 2.0 * a * abs(gap))
        wanted = math.copysign(min(self.rate_max, brake), gap)
        u_dot = self.u_dot + max(-a * dt, min(a * dt, wanted - self.u_dot))
        u_dot = max(-self.rate_max, min(self.rate_max, u_dot))
        landing = gap / dt  # the rate that ends this cycle on the target
        if (gap - u_dot * dt) * gap < 0.0 and abs(landing - self.u_dot) <= a * dt:
            u_dot = landing
        self.u = max(-self.u_max, min(self.u_max, self.u + u_dot * dt))
        self.u_dot = u_dot
        return self.u, self.u_dot


def envelope_bounds(gait: GaitFile, command_rate_hz: float) -> GaitBounds:
    """The bounds a gait's certificate must claim and its robot's limits must hold: the
    formula's own (``shared.gaiteval.gait_bounds``), or, for a gait with a steering block,
    those of every admissible steering (:func:`steered_bounds`) at the command rate."""
    c = coefficients(gait)
    bounds = gait_bounds(c)
    if gait.steering is None:
        return bounds
    return steered_bounds(bounds, c.offset, gait.steering, 1.0 / command_rate_hz)
