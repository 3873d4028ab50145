"""The one place where a rollout becomes a gait: fit → gait file (:func:`fit_gait`, the file
written by :func:`gait_from_fit`), then certify (:func:`distil`), with one set of defaults.

The CLI's ``fit`` and ``distill``, the demo, the report, the benchmarks and training's
evaluations call these; signing is the caller's (it needs a secret key).  Gait ids name the
form: ``ROBOT-fourier-k4h`` (harmonics of one fundamental), ``ROBOT-fourier-k8`` (independent
frequencies), ``ROBOT-serpentoid``.  :func:`fit_summary` and :func:`certification_summary` are
the one-paragraph texts the commands print.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from shared import __version__
from shared.command_law import CommandLaw
from shared.gaiteval import GaitCoefficients, coefficients, gait_bounds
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
    dump_gait,
    lowest_schema_version,
    parse_gait,
)
from shared.robot import RobotDescription, description_hash
from studio.gaits.certify import STOP_PREFIX, Certification, certify, now_utc
from studio.gaits.fit import Fit, serpentoid_terms
from studio.gaits.limits import Projection, ramps
from studio.gaits.periodic import (
    FitSummary,
    Form,
    ProjectedFit,
    Signal,
    finish_fit,
    project_rollout,
)
from studio.task.rollout import Rollout

DEFAULT_FORM: Form = "fourier"
DEFAULT_K = 4  # sines per joint
DEFAULT_HARMONIC = True  # harmonics of one fundamental (an exact period; see studio.gaits.periodic)
# distil's back-off when certification refuses a fit on the tracking guard alone: the largest
# uniform amplitude scale in [BACKOFF_FLOOR, 1) that certifies, by BACKOFF_STEPS bisections.
BACKOFF_FLOOR = 0.5
BACKOFF_STEPS = 4
TRACKING_CHECK = "replay:tracking_error"
# distil's answer when only stopped runs fail to track (``studio.gaits.certify.stop_checks``):
# the ramp-out lengthened by these factors in turn, the first that certifies kept.  A SEELS
# formula at its rate limit, stopped at 20 random instants (benchmarks/stop_anywhere.py):
# ramp-out 1.3 s past the tracking share in 5, ×2 in none; ×1.5 in 2 in a throw-away's draws.
RAMP_OUT_FACTORS = (2.0, 3.0)


@dataclass(frozen=True)
class Distilled:
    gait: GaitFile  # certified when ``certification.passed``
    certification: Certification
    summary: FitSummary


def gait_id(robot: RobotDescription, form: Form, k: int, harmonic: bool) -> str:
    """The default id of a distilled gait (see the module docstring)."""
    if form == "serpentoid":
        return f"{robot.name}-serpentoid"
    return f"{robot.name}-fourier-k{k}{'h' if harmonic else ''}"


def fit_gait(
    rollout: Rollout,
    robot: RobotDescription,
    *,
    form: Form = DEFAULT_FORM,
    k: int = DEFAULT_K,
    harmonic: bool = DEFAULT_HARMONIC,
    signal: Signal = "setpoint",
    duration: float | Literal["periodic"] | None = None,
    name: str | None = None,
    rollout_hash: str | None = None,
    projection: Projection = "scale",
    amplitude_scale: float = 1.0,
    projected: ProjectedFit | None = None,
    command_law: CommandLaw = "position",
) -> tuple[GaitFile, FitSummary]:
    """The uncertified gait file of ``rollout``'s fit.  ``duration`` (s of RUNNING, or
    ``"periodic"``) defaults to the rollout's episode; ``command_law`` the law its frames are
    sent under (``shared.command_law``; any but the position law makes it schema 2; a fit of
    the measured angles on the rate feed-forward is the policy's motion, commanded as it
    ran); ``amplitude_scale`` as
    :func:`studio.gaits.periodic.finish_fit`'s; ``projected``: the fit already made by
    :func:`studio.gaits.periodic.project_rollout` with these settings (else it is made here).
    Raises ValueError on a rollout that is not ``robot``'s or a K outside 1..256 (the fitter's
    own check)."""
    episode = rollout.episode_duration
    span = episode if duration is None else duration
    if projected is None:
        projected = project_rollout(rollout, robot, form, k, harmonic, signal, projection)
    fit, summary = finish_fit(projected, amplitude_scale)
    gait = gait_from_fit(
        fit,
        summary,
        robot,
        name or gait_id(robot, form, k, harmonic),
        span,
        rollout,
        rollout_hash=rollout_hash,
    )
    if command_law != "position":
        version = lowest_schema_version(gait.steering, command_law)
        update = {"schema_version": version, "command_law": command_law}
        gait = GaitFile.model_validate(gait.model_copy(update=update).model_dump())
    return gait, summary


def distil(
    rollout: Rollout,
    robot: RobotDescription,
    *,
    form: Form = DEFAULT_FORM,
    k: int = DEFAULT_K,
    harmonic: bool = DEFAULT_HARMONIC,
    signal: Signal = "setpoint",
    duration: float | Literal["periodic"] | None = None,
    replay_duration: float | None = None,
    name: str | None = None,
    rollout_hash: str | None = None,
    projection: Projection = "scale",
    tracking_backoff: bool = True,
    command_law: CommandLaw = "position",
) -> Distilled:
    """:func:`fit_gait`, then certify the gait.  The replay covers the gait's whole duration; a
    periodic gait's, ``replay_duration`` s (default: the rollout's episode).

    With ``tracking_backoff``, a fit refused on the tracking guard alone (its bounds, clamps and
    twist all pass: the joints cannot follow it at the description's gains and torque) is fitted
    again with every joint's sines scaled down together, and the largest scale in
    [``BACKOFF_FLOOR``, 1) that certifies is kept (the gait's note names the scales); a fit
    that does not certify even at the floor is returned as first refused."""

    projected = project_rollout(rollout, robot, form, k, harmonic, signal, projection)

    def attempt(scale: float) -> Distilled:
        gait, summary = fit_gait(
            rollout,
            robot,
            form=form,
            k=k,
            harmonic=harmonic,
            signal=signal,
            duration=duration,
            name=name,
            rollout_hash=rollout_hash,
            projection=projection,
            amplitude_scale=scale,
            projected=projected,
            command_law=command_law,
        )
        span = replay_duration
        if span is None and not isinstance(gait.duration, float):
            span = rollout.episode_duration
        result = lengthen_ramp_out(certify(gait, robot, replay_duration=span), robot, span)
        return Distilled(result.gait, result, summary)

    first = attempt(1.0)
    if not (tracking_backoff and refused_on_tracking_only(first.certification)):
        return first
    kept = attempt(BACKOFF_FLOOR)
    if not kept.certification.passed:
        return first
    low, high = BACKOFF_FLOOR, 1.0
    for _ in range(BACKOFF_STEPS):
        middle = 0.5 * (low + high)
        tried = attempt(middle)
        if tried.certification.passed:
            low, kept = middle, tried
        else:
            high = middle
    return kept


def _stop_tracking(name: str) -> bool:
    return name.startswith(STOP_PREFIX) and name.endswith(":" + TRACKING_CHECK)


def refused_on_tracking_only(result: Certification) -> bool:
    """Whether ``result`` failed, and only on the replay's tracking-error check (the
    certificate's replay's, or that of a stopped run)."""
    failed = [c.name for c in result.checks if not c.passed]
    return bool(failed) and all(n == TRACKING_CHECK or _stop_tracking(n) for n in failed)


def refused_on_stops_only(result: Certification) -> bool:
    """Whether ``result`` failed, and only on the tracking of runs stopped early."""
    failed = [c.name for c in result.checks if not c.passed]
    return bool(failed) and all(_stop_tracking(n) for n in failed)


def lengthen_ramp_out(
    result: Certification, robot: RobotDescription, span: float | None
) -> Certification:
    """``result`` if it certified or failed on anything but stopped runs' tracking; else its
    gait certified again (replay span ``span``) with the ramp-out × each of
    :data:`RAMP_OUT_FACTORS` in turn (rounded up to 0.1 s), the first that certifies (its note
    says so), or ``result`` when none does.  A ramp-out that blends the gait to zero faster than
    the joints can follow under their loads is what such a refusal measures."""
    if not refused_on_stops_only(result):
        return result
    gait = result.gait
    for factor in RAMP_OUT_FACTORS:
        ramp_out = math.ceil(gait.ramp_out * factor * 10.0 - 1e-9) / 10.0
        note = (
            f"{gait.provenance.note}; ramp-out {gait.ramp_out:g} → {ramp_out:g} s, so that a "
            "run stopped anywhere tracks"
        )
        longer = gait.model_copy(
            update={
                "ramp_out": ramp_out,
                "certificate": None,
                "provenance": gait.provenance.model_copy(update={"note": note}),
            }
        )
        tried = certify(parse_gait(dump_gait(longer)), robot, replay_duration=span)
        if tried.passed:
            return tried
    return result


def fit_summary(gait: GaitFile, summary: FitSummary) -> str:
    rms = summary.residual_rms
    return (
        f"fit: {gait.gait_id}: {summary.form}, K={summary.k}"
        + (" (harmonics of one fundamental)" if summary.harmonic else "")
        + f", f0 {summary.fundamental_hz:.4f} Hz, transient {summary.transient:.2f} s dropped, "
        f"residual RMS mean {rms.mean():.4f} rad / worst {rms.max():.4f} rad"
        + (
            f"; {int((summary.scale < 1).sum())} joints' amplitudes scaled to stay certifiable"
            if (summary.scale < 1).any()
            else ""
        )
    )


def certification_summary(result: Certification) -> str:
    failed = [c for c in result.checks if not c.passed]
    lines = [f"certify: {len(result.checks) - len(failed)}/{len(result.checks)} checks pass"]
    gait = result.gait
    b = gait_bounds(coefficients(gait))
    lines.append(
        f"  bounds: max |φ| {b.max_abs_position.max():.3f} rad, max |φ̇| "
        f"{b.max_abs_velocity.max():.3f} rad/s, max |φ̈| {b.max_abs_acceleration.max():.2f} rad/s²"
    )
    m = result.metrics
    if m is not None:
        lines.append(
            f"  replay: {m.duration:.1f} s, distance {m.distance:.2f} m, speed {m.speed:.3f} m/s, "
            f"lateral divergence {m.lateral_divergence:.2f} m, "
            f"peak torque {m.peak_torque:.1f} N·m, "
            f"max tracking error {m.max_tracking_error:.3f} rad, clamps {m.guard_clamps}"
        )
    lines.extend(f"  REFUSED {c.name}: {c.detail}" for c in failed)
    return "\n".join(lines)


def derived_gait(
    gait: GaitFile,
    robot: RobotDescription,
    c: GaitCoefficients,
    suffix: str,
    what: str,
    **updates: object,
) -> GaitFile:
    """Another formula made from ``gait`` (``studio.gaits.mirror``, ``studio.gaits.retime``): the
    fourier gait of ``c`` with ``gait``'s robot, ramps, duration, command law and provenance,
    its id ``gait``'s plus ``suffix`` (within the id's 64 characters), ``what`` leading its
    note; uncertified and without a steering block (it is another formula for the physics), at
    the lowest schema version its law allows.  ``updates``: other fields it changes (ramps)."""
    note = what if not gait.provenance.note else f"{what}; that gait: {gait.provenance.note}"
    return GaitFile.model_validate(
        gait.model_copy(
            update={
                "schema_version": lowest_schema_version(None, gait.command_law),
                "gait_id": f"{gait.gait_id[: 64 - len(suffix)]}{suffix}",
                "form": fourier_form(c, robot.joint_names),
                "steering": None,
                "certificate": None,
                "provenance": gait.provenance.model_copy(
                    update={"note": note, "fit_residuals": ()}
                ),
                **updates,
            }
        ).model_dump()
    )


def fourier_form(c: GaitCoefficients, names: tuple[str, ...]) -> FourierForm:
    """The gait file's fourier form of ``c`` (joints ``names`` in order): each joint's sines
    strongest first, the ones of zero amplitude (padding) left out, phases within [0, 2π)."""
    return FourierForm(
        kind="fourier",
        joints=tuple(
            FourierJoint(
                joint=name,
                offset=float(c.offset[j]),
                components=tuple(
                    FourierComponent(
                        amplitude=float(c.amplitude[j, i]),
                        frequency_hz=float(c.frequency_hz[j, i]),
                        # Within one turn, as the schema has it: a search or a sensitivity
                        # draw that moves a phase past 2π means the same sine.
                        phase=float(c.phase[j, i] % (2.0 * np.pi)),
                    )
                    for i in np.argsort(-c.amplitude[j])
                    if c.amplitude[j, i] > 0.0
                ),
            )
            for j, name in enumerate(names)
        ),
    )


def gait_from_fit(
    fit: Fit,
    summary: FitSummary,
    robot: RobotDescription,
    gait_id: str,
    duration: float | Literal["periodic"],
    rollout: Rollout | None = None,
    rollout_hash: str | None = None,
    source: str | None = None,
) -> GaitFile:
    """An uncertified gait file of ``fit`` for ``robot``; ``source`` names what was fitted in
    its provenance note (default: the rollout's signal)."""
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
        gait_form = fourier_form(c, names)
    ramp_in, ramp_out = ramps(c, robot)
    meta = rollout.meta if rollout is not None else {}
    mode = "harmonics of one shared fundamental" if summary.harmonic else "independent frequencies"
    form_text = (
        "serpentoid (eq. 9, curve_fit)"
        if summary.form == "serpentoid"
        else f"fourier K={summary.k} ({mode})"
    )
    fitted = source if source is not None else f"the rollout's {summary.signal} signal"
    note = (
        f"{form_text} of {fitted}; "
        f"f0 {summary.fundamental_hz:.4f} Hz; "
        f"{summary.transient:.2f} s start-up transient dropped, {summary.fitted_span:.2f} s fitted"
    )
    constrained = [n for n, x in zip(names, summary.constrained, strict=True) if x]
    if constrained:
        note += "; re-fitted under the rate, acceleration and envelope limits: " + ", ".join(
            constrained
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
