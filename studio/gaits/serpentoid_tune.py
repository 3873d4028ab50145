"""The paper's serpentoid baseline (eq. 1), tuned by a documented search at the RL gait's limits.

Eq. 1 gives joint n, counted head to tail from 0, the wave

    φ(n, t) = β_e + A_e sin(ω_s n + ω_t t)        n even
    φ(n, t) = β_o + A_o sin(ω_s n + ω_t t + δ)    n odd

On SEELS (pitch, yaw, pitch, ...) that is the classical sidewinder; on EELS (twist, bend, twist,
...) it is applied the same way over the joint index, even = twist, odd = bend.  It is a paper
eq. 9 serpentoid (``shared.gaitfile.SerpentoidForm``) whose per-joint amplitude, offset and phase
are set by parity, so the gait file, its proved bounds and its replay are the ones any gait gets.

:func:`tune_serpentoid` runs CMA-ES (the ``cma`` package) over the seven numbers, in units of
``STEPS`` (a "sensible nudge" of each: 0.05 rad of offset, 0.1 rad of amplitude, 0.1 rad of
spatial frequency per joint, 0.05 Hz of temporal frequency, 0.2 rad of phase lead), inside the box
of :func:`search_box` (offsets and amplitudes within the joint envelope, amplitudes ≥ 0,
0.1–1.5 Hz, ω_s and δ in [−π, π]).  Every candidate is **projected** into the certified
limits before it is replayed (:func:`project_into_limits`: offsets into the envelope, then each
parity's amplitude scaled down until the proved rate, acceleration and envelope bounds hold, as
``studio.gaits.limits.scale_into_limits`` does for any gait); a candidate whose projection still
fails ``studio.gaits.certify.bound_checks`` is scored ``FAILED`` without a replay.  The score is
``studio.gaits.search.score_gait``'s (distance along the line − weight × lateral excess,
``FAILED`` when the replay would not certify), so the baseline and the direct search answer to one
objective.  CMA-ES only ranks: it is told ``FAILED`` + distance for a failed replay (every
failure below every pass, failures ordered by how far they went), so a generation of failures
— the whole neighbourhood of a start that fails, as the hand-made numbers do on EELS — still
gives it a direction instead of a flat landscape; the scores reported are score_gait's.

ω_s spans [−π, π] rather than [0, π]: per integer joint index ω_s ≡ ω_s + 2π, so that is every
spatial frequency, and the sign is the wave's direction along the chain — half the gaits,
the mirror images that travel the other way, would be out of reach with ω_s ≥ 0.

The best candidate is certified in full at the end (:func:`studio.gaits.certify.certify`): what
comes out is a certified gait or a refusal with its reasons.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import astuple, dataclass, field

import numpy as np
import numpy.typing as npt

from shared import __version__
from shared.gaiteval import coefficients
from shared.gaitfile import GaitFile, Provenance, RobotRef, SerpentoidForm, SerpentoidJoint
from shared.robot import RobotDescription, description_hash
from studio.errors import ConfigError, FitError
from studio.extras import require
from studio.gaits.certify import Certification, acceleration_limits, bound_checks, certify, now_utc
from studio.gaits.cmaes import run_strategy
from studio.gaits.limits import ENVELOPE_HEADROOM, ramps, scale_into_limits
from studio.gaits.search import FAILED, ReplayScore, SearchSettings, score_gait
from studio.sim.replay import DEFAULT_DURATION
from studio.task.handmade import (
    FREQUENCY_HZ,
    PHASE_PER_ASSEMBLY,
    PITCH_AMPLITUDE,
    YAW_AMPLITUDE,
    YAW_LEAD,
)

FloatArray = npt.NDArray[np.float64]
TWO_PI = 2.0 * math.pi

# Search units (parameter per unit of the CMA-ES point), in Eq1Parameters' field order.
STEPS = np.array([0.05, 0.05, 0.1, 0.1, 0.1, TWO_PI * 0.05, 0.2])  # rad, rad, rad/joint, rad/s
FREQUENCY_RANGE_HZ = (0.1, 1.5)


@dataclass(frozen=True)
class Eq1Parameters:
    """The seven numbers of paper eq. 1 (rad, rad/joint index, rad/s)."""

    beta_even: float  # rad, offset β_e of the even joints
    beta_odd: float  # rad, offset β_o of the odd joints
    a_even: float  # rad, amplitude A_e ≥ 0
    a_odd: float  # rad, amplitude A_o ≥ 0
    omega_s: float  # rad per joint index, spatial frequency
    omega_t: float  # rad/s, temporal frequency
    delta: float  # rad, phase lead of the odd joints

    def __post_init__(self) -> None:
        values = astuple(self)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"eq. 1 parameters must be finite, got {values}")
        if self.a_even < 0 or self.a_odd < 0 or self.omega_t < 0:
            raise ConfigError("eq. 1 amplitudes and omega_t must be ≥ 0")
        if abs(self.omega_s) > TWO_PI:
            raise ConfigError(f"omega_s must be within ±2π rad per joint, got {self.omega_s}")

    def as_array(self) -> FloatArray:
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def from_array(cls, x: FloatArray) -> Eq1Parameters:
        if np.shape(x) != (7,):
            raise ValueError(f"eq. 1 has 7 parameters, got shape {np.shape(x)}")
        return cls(*(float(v) for v in x))


def hand_made_parameters(robot: RobotDescription) -> Eq1Parameters:
    """The hand-made serpentoid sidewinder (``studio.task.handmade``: pitch 0.4, yaw 0.8 rad, 0.5
    Hz, 2π/5 rad per assembly, yaw leading by π/2) as eq. 1.  On SEELS it is that gait exactly; on
    EELS the same numbers drive twist (even) and bend (odd), and fail the replay's tracking
    check there (measured: 0.49 rad sustained against 0.40 allowed).  Raises ValueError unless
    the robot has two joints per assembly."""
    per_assembly = _joints_per_assembly(robot)
    omega_s = PHASE_PER_ASSEMBLY / per_assembly
    # Joint 2k + 1, the yaw of assembly k, lags its assembly's phase by ω_s: δ = lead − ω_s.
    return Eq1Parameters(
        beta_even=0.0,
        beta_odd=0.0,
        a_even=PITCH_AMPLITUDE,
        a_odd=YAW_AMPLITUDE,
        omega_s=omega_s,
        omega_t=TWO_PI * FREQUENCY_HZ,
        delta=YAW_LEAD - omega_s,
    )


def _joints_per_assembly(robot: RobotDescription) -> int:
    assemblies = robot.links.count - 1
    if robot.n_joints != 2 * assemblies:
        raise FitError(
            f"{robot.name}: eq. 1 alternates two joints per assembly; it has {robot.n_joints} "
            f"joints on {assemblies} assemblies"
        )
    return 2


def parity_mask(robot: RobotDescription) -> npt.NDArray[np.bool_]:
    """True for the odd joints.  Raises ValueError unless the joints of each parity are of one
    kind, axis and set of limits (eq. 1 gives them one wave, so one projection must fit all)."""
    _joints_per_assembly(robot)
    lower, upper = robot.safe_position_limits()
    limits = np.stack([lower, upper, robot.velocity_limits(), acceleration_limits(robot)], 1)
    for n, joint in enumerate(robot.joints):
        first = robot.joints[n % 2]
        if (joint.kind, joint.axis) != (first.kind, first.axis) or not np.allclose(
            limits[n], limits[n % 2]
        ):
            raise FitError(
                f"{robot.name}: joint {joint.name} ({'odd' if n % 2 else 'even'}) differs in "
                f"kind, axis or limits from {first.name}; eq. 1 needs one wave per parity"
            )
    odd: npt.NDArray[np.bool_] = np.arange(robot.n_joints) % 2 == 1
    return odd


def _wrap(angle: float) -> float:
    """Into (−π, π]."""
    return float(math.pi - (math.pi - angle) % TWO_PI)


def eq1_form(robot: RobotDescription, params: Eq1Parameters) -> SerpentoidForm:
    """The eq. 9 serpentoid form of eq. 1 for ``robot``: per joint, by parity, the amplitude,
    the offset and the phase (0 even, δ wrapped into (−π, π] odd).  Raises ValueError for a
    robot eq. 1 does not fit (see :func:`parity_mask`)."""
    odd = parity_mask(robot)
    p = params
    joints = tuple(
        SerpentoidJoint(
            joint=joint.name,
            amplitude=p.a_odd if is_odd else p.a_even,
            offset=p.beta_odd if is_odd else p.beta_even,
            phase=_wrap(p.delta) if is_odd else 0.0,
        )
        for joint, is_odd in zip(robot.joints, odd, strict=True)
    )
    return SerpentoidForm(kind="serpentoid", omega_t=p.omega_t, omega_s=p.omega_s, joints=joints)


def eq1_gait(
    robot: RobotDescription,
    params: Eq1Parameters,
    gait_id: str | None = None,
    note: str | None = None,
) -> GaitFile:
    """An uncertified, periodic gait file of :func:`eq1_form` (``gait_id`` default
    ``<robot>-serpentoid-eq1``), ramps from ``studio.gaits.limits.ramps``.  A wave outside the
    envelope or the acceleration limit still makes a file (certification refuses it).

    Raises ValueError for a robot eq. 1 does not fit, and for a wave whose own rate reaches a
    joint's set-point rate limit (no ramp onto it exists: :func:`project_into_limits` first)."""
    form = eq1_form(robot, params)
    try:
        ramp_in, ramp_out = ramps(coefficients(form), robot)
    except ValueError as exc:
        raise FitError(
            f"{robot.name}: eq. 1 wave {params} reaches the set-point rate limit ({exc}); "
            "project_into_limits first"
        ) from exc
    p = params
    text = (
        f"paper eq. 1: β_e {p.beta_even:+.4f}, β_o {p.beta_odd:+.4f}, A_e {p.a_even:.4f}, "
        f"A_o {p.a_odd:.4f} rad, ω_s {p.omega_s:.4f} rad/joint, ω_t {p.omega_t:.4f} rad/s, "
        f"δ {p.delta:+.4f} rad"
    )
    return GaitFile(
        schema_version=1,
        gait_id=gait_id or f"{robot.name}-serpentoid-eq1",
        robot=RobotRef(name=robot.name, description_hash=description_hash(robot)),
        form=form,
        duration="periodic",
        ramp_in=ramp_in,
        ramp_out=ramp_out,
        provenance=Provenance(
            created_at=now_utc(),
            code_version=__version__,
            note=text if note is None else f"{note}; {text}",
        ),
    )


def eq1_parameters(gait: GaitFile, robot: RobotDescription) -> Eq1Parameters:
    """The eq. 1 parameters of a serpentoid gait file (the inverse of :func:`eq1_gait`; a
    phase common to every joint is dropped, which only shifts the gait in time).

    Raises ValueError when the gait is for another robot or not in its joint order, is not a
    serpentoid, or its joints do not share one amplitude, offset and phase per parity."""
    if gait.robot.name != robot.name or list(gait.joint_names) != list(robot.joint_names):
        raise FitError(f"gait {gait.gait_id!r} is not for {robot.name} in its joint order")
    form = gait.form
    if not isinstance(form, SerpentoidForm):
        raise FitError(f"gait {gait.gait_id!r} is {form.kind}, not an eq. 1 serpentoid")
    odd = parity_mask(robot)
    rows = np.array([[j.amplitude, j.offset, j.phase] for j in form.joints])
    # Eq. 1's even phase is 0: a phase common to every joint is taken as a time shift.
    rows[:, 2] = np.pi - (np.pi - (rows[:, 2] - rows[0, 2])) % TWO_PI
    for parity in (~odd, odd):
        if not np.allclose(rows[parity], rows[parity][0], atol=1e-12):
            raise FitError(f"gait {gait.gait_id!r} has no single wave per joint parity")
    even, odd_row = rows[0], rows[1]
    return Eq1Parameters(
        beta_even=float(even[1]),
        beta_odd=float(odd_row[1]),
        a_even=float(even[0]),
        a_odd=float(odd_row[0]),
        omega_s=form.omega_s,
        omega_t=form.omega_t,
        delta=_wrap(float(odd_row[2])),
    )


def _envelope(robot: RobotDescription) -> tuple[FloatArray, FloatArray]:
    """(lower, upper) of the even joint and of the odd joint, rad, less the projection's
    headroom (``studio.gaits.limits.ENVELOPE_HEADROOM``)."""
    lower, upper = robot.safe_position_limits()
    return lower[:2] + ENVELOPE_HEADROOM, upper[:2] - ENVELOPE_HEADROOM


def search_box(robot: RobotDescription) -> tuple[Eq1Parameters, Eq1Parameters]:
    """(lowest, highest) parameters the search may try: offsets within the envelope, amplitudes
    from 0 to half its width, ω_s in [−π, π] rad/joint, ω_t in ``FREQUENCY_RANGE_HZ`` × 2π, δ in
    [−π, π].  Whether a point's wave fits the limits is :func:`project_into_limits`' work."""
    parity_mask(robot)
    (low_even, low_odd), (high_even, high_odd) = (e.tolist() for e in _envelope(robot))
    low_hz, high_hz = FREQUENCY_RANGE_HZ
    return (
        Eq1Parameters(low_even, low_odd, 0.0, 0.0, -math.pi, TWO_PI * low_hz, -math.pi),
        Eq1Parameters(
            high_even,
            high_odd,
            (high_even - low_even) / 2,
            (high_odd - low_odd) / 2,
            math.pi,
            TWO_PI * high_hz,
            math.pi,
        ),
    )


def project_into_limits(params: Eq1Parameters, robot: RobotDescription) -> Eq1Parameters:
    """``params`` made certifiable: ``studio.gaits.limits.scale_into_limits`` on its gait (offsets
    clipped into the envelope, each joint's amplitude scaled down, never up, until its proved
    rate, acceleration and envelope bounds hold with headroom), read back per parity (the
    smallest scale of the parity's joints).  Frequencies and phases are kept.  Raises
    ValueError for a robot eq. 1 does not fit."""
    odd = parity_mask(robot)
    projected, scale = scale_into_limits(coefficients(eq1_form(robot, params)), robot)
    return Eq1Parameters(
        beta_even=float(projected.offset[~odd][0]),
        beta_odd=float(projected.offset[odd][0]),
        a_even=params.a_even * float(scale[~odd].min()),
        a_odd=params.a_odd * float(scale[odd].min()),
        omega_s=params.omega_s,
        omega_t=params.omega_t,
        delta=params.delta,
    )


@dataclass(frozen=True)
class TuneResult:
    params: Eq1Parameters  # the best point, projected into the limits
    gait: GaitFile  # certified when ``certification.passed``
    certification: Certification
    start_params: Eq1Parameters  # the start, projected into the limits
    start: ReplayScore
    best: ReplayScore
    evaluations: int  # candidates scored (each one replay, or a FAILED without one)
    wall_s: float
    history: list[tuple[int, float]] = field(default_factory=list)  # (evaluations, best score)


def score_parameters(
    params: Eq1Parameters, robot: RobotDescription, settings: SearchSettings
) -> tuple[Eq1Parameters, ReplayScore]:
    """Project ``params`` (:func:`project_into_limits`), then score their gait with
    ``studio.gaits.search.score_gait``; ``FAILED`` without a replay if the projected gait still
    misses ``studio.gaits.certify.bound_checks``.  Returns (projected parameters, evaluation)."""
    projected = project_into_limits(params, robot)
    gait = eq1_gait(robot, projected)
    if not all(check.passed for check in bound_checks(gait, robot)):
        return projected, ReplayScore(FAILED, 0.0, math.inf, False)
    return projected, score_gait(gait, robot, settings)


def _ranking(evaluation: ReplayScore) -> float:
    """What CMA-ES minimises (see the module text): −score, failures ordered by distance."""
    if evaluation.certifiable:
        return -evaluation.score
    if math.isfinite(evaluation.lateral):  # replayed, then refused
        return -(FAILED + evaluation.distance)
    return -2.0 * FAILED


def tune_serpentoid(
    robot: RobotDescription,
    start: Eq1Parameters | GaitFile | None = None,
    budget: int = 200,
    duration: float = DEFAULT_DURATION,
    lateral_limit: float = 0.5,
    seed: int = 0,
    progress: Callable[[int, float], None] | None = None,
    *,
    sigma: float = 3.0,
    popsize: int | None = None,
    lateral_weight: float = 10.0,
) -> TuneResult:
    """CMA-ES over eq. 1's seven parameters (see the module text) from ``start`` (default
    :func:`hand_made_parameters`; a gait file is read by :func:`eq1_parameters`), ``budget``
    scored candidates of ``duration`` s each; ``sigma`` is the initial step in ``STEPS`` units,
    ``popsize`` defaults to CMA-ES's 4 + 3 ln 7 = 9.  ``progress(evaluations, best score)``
    after each generation.  The tuned gait is ``<robot>-serpentoid-tuned``, certified with a
    replay of ``duration`` s.  Raises ValueError for a robot eq. 1 does not fit or a start gait
    of another robot or joint order, StudioDependencyError without ``cma``."""
    settings = SearchSettings(
        budget=budget,
        sigma=sigma,
        duration=duration,
        lateral_limit=lateral_limit,
        lateral_weight=lateral_weight,
        popsize=popsize,
        seed=seed,
    )
    if isinstance(start, GaitFile):
        start = eq1_parameters(start, robot)
    if start is None:
        start = hand_made_parameters(robot)
    cma = require("cma")
    started = time.perf_counter()
    box_low, box_high = (b.as_array() / STEPS for b in search_box(robot))

    def point(x: FloatArray) -> Eq1Parameters:
        return Eq1Parameters.from_array(np.clip(x, box_low, box_high) * STEPS)

    x0 = np.clip(start.as_array() / STEPS, box_low, box_high)
    start_params, start_eval = score_parameters(point(x0), robot, settings)
    options: dict[str, object] = {
        "seed": seed + 1,  # cma treats 0 as "draw one"
        "maxfevals": budget,
        "bounds": [list(box_low), list(box_high)],
        "tolflatfitness": budget,  # failures ranked by distance are rarely flat; never stop on it
        "verbose": -9,
    }
    if popsize is not None:
        options["popsize"] = popsize
    strategy = cma.CMAEvolutionStrategy(x0, sigma, options)
    outcome = run_strategy(
        strategy,
        budget,
        lambda points: [score_parameters(point(x), robot, settings) for x in points],
        score=lambda result: result.score,
        rank=_ranking,
        start=(start_params, start_eval),
        progress=progress,
    )
    best_params, best, evaluations = outcome.best_point, outcome.best, outcome.evaluations
    chosen = eq1_gait(
        robot,
        best_params,
        gait_id=f"{robot.name}-serpentoid-tuned",
        note=(
            f"eq. 1 serpentoid tuned by CMA-ES (studio.gaits.serpentoid_tune): {evaluations} "
            f"replays of "
            f"{duration:g} s, lateral limit {lateral_limit:g} m, seed {seed}"
        ),
    )
    certification = certify(chosen, robot, replay_duration=duration)
    return TuneResult(
        params=best_params,
        gait=certification.gait,
        certification=certification,
        start_params=start_params,
        start=start_eval,
        best=best,
        evaluations=evaluations,
        wall_s=time.perf_counter() - started,
        history=outcome.history,
    )
