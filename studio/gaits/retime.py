"""A gait retimed at the same rate: every frequency × k, every amplitude ÷ k.

A sine's rate is a·2πf, so the retimed gait ``a/k · sin(2π·kf·t + p)`` keeps every joint's proved
rate bound, the budget a distilled gait is fitted against (``studio.gaits.limits``: 0.9 of the
limit), while it swings less and faster: its acceleration bound grows by k and its reach
shrinks by k.  The offsets, the phases and the provenance stay; the sines are projected back
into the limits where the acceleration bound passes them (``scale_into_limits``), and the
ramps are sized afresh.  It is another formula for the physics, so it comes back uncertified
and without a steering block.

Why: a fit of a policy is scaled down to that rate budget (the policy's own set-points run at
0.95 of the limit and its joints reach 1.12 of it), and at the fit's own frequency the budget
goes into amplitude.  Measured on the rate feed-forward K = 2 fit of ``zoo/eels-smooth``'s
measured joint angles (``docs/results.md``; open loop, 30 s of gait, the chassis's straight
displacement over the last two thirds of RUNNING): 1.07 m/s at k = 1, 1.18 at 1.15, 1.48–1.50
at 1.2–1.25, 1.28 at 1.3–1.35, 0.57 at 1.5 (another cycle); the policy runs 1.29 m/s.  Such a
gait may have two cycles, and which one it settles into is set by where its ramp-in begins:
``shift`` starts the formula later in its own time (K = 1.3 started 0.4 of its period on settles
at 1.27 m/s from every start nudged by 1e-3 rad; from 0.5, into either).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from shared.gaiteval import GaitCoefficients, coefficients
from shared.gaitfile import GaitFile, SerpentoidForm
from shared.robot import RobotDescription
from studio.errors import StudioError
from studio.gaits.limits import ramps, scale_into_limits
from studio.gaits.pipeline import derived_gait

TWO_PI = 2.0 * math.pi
MIN_FACTOR, MAX_FACTOR = 0.25, 4.0  # beyond these a "retime" is another gait altogether
SCALED = 1.0 - 1e-4  # a scale below this moved a joint; above it, the bounds' own rounding


def retimed(
    gait: GaitFile, robot: RobotDescription, factor: float, shift: float = 0.0
) -> tuple[GaitFile, np.ndarray]:
    """``gait`` retimed by ``factor`` (module text), uncertified, and the scale per joint that
    brought it back into the limits (1, or within :data:`SCALED` of it, where none was needed).
    ``shift`` s moves the retimed formula's time origin on: φ(t) becomes φ(t + shift), every
    phase + 2π·f·shift, so its ramp-in starts from another point of its cycle (a gait with two
    cycles may settle into one or the other by it: ``docs/results.md``).  Raises StudioError
    for a serpentoid gait, a gait for another robot's joints, a factor outside
    [:data:`MIN_FACTOR`, :data:`MAX_FACTOR`] or a shift that is not finite."""
    if not (math.isfinite(factor) and MIN_FACTOR <= factor <= MAX_FACTOR):
        raise StudioError(
            f"factor {factor:g}: retime by a factor within [{MIN_FACTOR:g}, {MAX_FACTOR:g}]"
        )
    if not math.isfinite(shift):
        raise StudioError(f"shift {shift}: give a finite number of seconds")
    if isinstance(gait.form, SerpentoidForm):
        raise StudioError(f"gait {gait.gait_id!r} is a serpentoid: retime works on fourier gaits")
    if gait.joint_names != robot.joint_names:
        raise StudioError(f"gait {gait.gait_id!r} is not for {robot.name} in its joint order")
    c = coefficients(gait)
    faster = GaitCoefficients(
        offset=c.offset.copy(),
        amplitude=c.amplitude / factor,
        frequency_hz=c.frequency_hz * factor,
        phase=c.phase.copy(),
    )
    projected, scale = scale_into_limits(faster, robot)
    # Shifted after the projection, which a shift cannot change (the bounds are the gait's
    # extremes over a whole period) but its sampled bounds would move in the last digits.  No
    # shift adds 0.0: the plain retime to the bit.  The file's form wraps the phases.
    projected = dataclasses.replace(
        projected, phase=projected.phase + TWO_PI * projected.frequency_hz * shift
    )
    ramp_in, ramp_out = ramps(projected, robot)
    note = f"{gait.gait_id} retimed: frequencies ×{factor:g}, amplitudes ÷{factor:g}"
    if shift:
        note += f", started {shift:g} s on in its own time"
    if np.any(scale < SCALED):
        scaled = ", ".join(
            f"{name} ×{s:.3f}"
            for name, s in zip(robot.joint_names, scale, strict=True)
            if s < SCALED
        )
        note += f", scaled into the limits: {scaled}"
    suffix = f"-x{factor:g}" + (f"-s{shift:g}" if shift else "")
    result = derived_gait(gait, robot, projected, suffix, note, ramp_in=ramp_in, ramp_out=ramp_out)
    return result, scale
