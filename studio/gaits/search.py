"""Direct search in the certified space: CMA-ES over a gait's coefficients.

The obvious reviewer's question of the method — is RL needed, or only a good start? — and a way
to close the distillation gap: start from a gait (the distilled RL gait, a tuned serpentoid, the
hand-made one) and let CMA-ES (the ``cma`` package) move it, judged only by what certification
judges — the closed-loop replay through the onboard guards (``studio.sim.replay``).

Search space, 2J numbers for J joints: each joint's offset β_j (in units of ``offset_step``
rad) and the logarithm of a scale on its amplitudes.  Frequencies and phases stay, so the wave
keeps its timing; offsets steer a sidewinder and amplitude balance sets its straightness and
speed.  With ``phase_step`` > 0 a third block of J numbers shifts each joint's whole signal in
time by ``phase_step`` rad of its fundamental per unit (every component by its own multiple, so
the joint's waveform keeps its shape): that moves the wave's spatial phase between joints, which
sets the direction a sidewinder travels relative to its body.

Every candidate is first made certifiable by its bounds (``studio.gaits.limits
.scale_into_limits``: offsets into the envelope, amplitudes within the rate and acceleration
limits), so the search never leaves the certified space.

Score of a candidate (higher is better), from its replay of ``duration`` s:
distance along the line − ``lateral_weight`` × max(0, lateral divergence − ``lateral_limit``);
with ``frictions`` set, the worst of that over one replay per ground friction µ (a gait that
keeps to the line on one µ may turn off it on another: this asks for one that holds on all),
and ``FAILED`` when the replay diverged, a guard clamped, or the tracking error the executor
watches went past what certification allows.  With ``steered_worlds`` > 0 the score is instead
the one ``studio.gaits.steered_score`` gives: the candidate steered afresh and run holding a line
in that many drawn worlds, judged on the heading-hold bar (the open-loop replay still decides
whether it is certifiable).  The best candidate is certified in full at the
end (:func:`studio.gaits.certify.certify`), so what comes out is a certified gait or a refusal.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from shared.gaiteval import GaitCoefficients, coefficients
from shared.gaitfile import GaitFile, dump_gait, parse_gait
from shared.robot import RobotDescription
from studio.errors import ConfigError, FitError
from studio.extras import require
from studio.gaits.certify import (
    Certification,
    certify,
    periodic_span,
    replay_checks,
    replay_prefix_failure,
)
from studio.gaits.cmaes import run_strategy
from studio.gaits.limits import ramps, scale_into_limits
from studio.gaits.pipeline import fourier_form
from studio.gaits.steered_score import (
    BlockOptions,
    Reference,
    SteeredScore,
    drawn_worlds,
    steered_scores,
)
from studio.sim.cluster import work_pool
from studio.sim.physics import ModelVariant
from studio.sim.replay import DEFAULT_DURATION, Replay, replay_population

FloatArray = npt.NDArray[np.float64]
FAILED = -1e3  # score of a candidate whose replay would not certify
PHASE_STEP = 0.05  # rad of the fundamental per unit: the CLI's --phases


@dataclass(frozen=True)
class SearchSettings:
    budget: int = 300  # replays
    sigma: float = 0.5  # CMA-ES initial step, in the units below
    offset_step: float = 0.05  # rad of offset per unit of x
    scale_step: float = 0.1  # log amplitude scale per unit of x
    duration: float = DEFAULT_DURATION  # s of gait replayed per candidate
    lateral_limit: float = 0.5  # m of lateral divergence that cost nothing
    lateral_weight: float = 10.0  # m of distance lost per m beyond the limit
    popsize: int | None = None  # default: CMA-ES's 4 + 3 ln(2J)
    seed: int = 0
    phase_step: float = 0.0  # rad of the fundamental per unit of x; 0: phases stay (2J numbers)
    frictions: tuple[float, ...] = ()  # µ of the replays scored (worst counts); (): the model's
    # Processes a generation's replays run on (studio.sim.replay.replay_population), or a Ray
    # address to run them there (studio.sim.cluster: "local" or a cluster's head); the result is
    # the same wherever they run.
    workers: int = 1
    address: str | None = None
    # Steered scoring (studio.gaits.steered_score): each candidate also steered afresh and
    # scored by heading-hold runs in this many drawn worlds (0: the open-loop score alone), from
    # ``world_seed``, the lines over ``yaw_span`` degrees, against ``reference``.
    steered_worlds: int = 0
    world_seed: int = 1000
    yaw_span: tuple[float, float] = (-15.0, 15.0)
    capsule_worlds: int = 0  # more worlds, drawn alike, with one-link capsules
    reference: Reference | None = None
    # The steering block's options each candidate is given (steer's defaults unless set).
    block: BlockOptions = field(default_factory=BlockOptions)

    def __post_init__(self) -> None:
        if self.budget < 1 or self.duration <= 0 or self.sigma <= 0:
            raise ConfigError("budget, duration and sigma must be positive")
        if self.offset_step <= 0 or self.scale_step <= 0 or self.lateral_weight < 0:
            raise ConfigError("offset_step and scale_step must be positive, lateral_weight ≥ 0")
        if self.phase_step < 0:
            raise ConfigError(f"phase_step must be ≥ 0, got {self.phase_step}")
        if self.workers < 1:
            raise ConfigError(f"workers must be at least 1, got {self.workers}")
        if not all(math.isfinite(mu) and mu > 0 for mu in self.frictions):
            raise ConfigError(f"frictions must be positive, got {self.frictions}")
        if self.steered_worlds < 0:
            raise ConfigError(f"steered_worlds must be ≥ 0, got {self.steered_worlds}")
        if self.capsule_worlds < 0 or (self.capsule_worlds and not self.steered_worlds):
            raise ConfigError(
                f"capsule_worlds must be ≥ 0 and needs steered_worlds, got {self.capsule_worlds}"
            )
        if self.block != BlockOptions() and not self.steered_worlds:
            raise ConfigError(f"a steering block's options need steered_worlds, got {self.block}")
        if self.steered_worlds and self.reference is None:
            raise ConfigError("steered scoring needs a reference distance (the policy's)")

    def dimensions(self, n_joints: int) -> int:
        """Numbers in a search point for ``n_joints`` joints: 2J, or 3J with phase shifts."""
        return (3 if self.phase_step > 0 else 2) * n_joints


@dataclass(frozen=True)
class ReplayScore:
    """What one candidate's replay scored (a policy's is ``studio.learn.evaluation.Evaluation``)."""

    score: float
    distance: float  # m along the line
    lateral: float  # m, largest
    certifiable: bool  # the replay passed certification's replay checks
    steered: SteeredScore | None = None  # with steered scoring: ``score`` is its score


@dataclass(frozen=True)
class SearchResult:
    gait: GaitFile  # certified when ``certification.passed``
    certification: Certification
    start: ReplayScore
    best: ReplayScore
    evaluations: int
    wall_s: float
    history: list[tuple[int, float]] = field(default_factory=list)  # (evaluations, best score)


def candidate(c: GaitCoefficients, x: FloatArray, settings: SearchSettings) -> GaitCoefficients:
    """The coefficients at search point ``x`` (2J or 3J,), before projection into the limits."""
    n = c.n_joints
    size = settings.dimensions(n)
    if x.shape != (size,):
        raise ValueError(f"search point must be ({size},), got {x.shape}")
    offset = c.offset + settings.offset_step * x[:n]
    scale = np.exp(settings.scale_step * x[n : 2 * n])
    phase = c.phase
    if settings.phase_step > 0:
        # A time shift of joint j by τ_j moves each component's phase by 2π f τ_j; τ_j is
        # phase_step·x_j rad of the gait's lowest frequency.
        lowest = float(c.frequency_hz[c.amplitude > 0].min(initial=np.inf))
        if math.isfinite(lowest):
            shift = settings.phase_step * x[2 * n :] / (2 * math.pi * lowest)
            phase = np.mod(c.phase + 2 * math.pi * c.frequency_hz * shift[:, None], 2 * math.pi)
    return GaitCoefficients(offset, c.amplitude * scale[:, None], c.frequency_hz, phase)


def gait_with(
    gait: GaitFile, c: GaitCoefficients, robot: RobotDescription, gait_id: str, note: str
) -> GaitFile:
    """An uncertified fourier gait file of ``c``, otherwise like ``gait`` (duration, robot)."""
    form = fourier_form(c, robot.joint_names)
    ramp_in, ramp_out = ramps(c, robot)
    return gait.model_copy(
        update={
            "gait_id": gait_id,
            "form": form,
            "ramp_in": ramp_in,
            "ramp_out": ramp_out,
            "certificate": None,
            "provenance": gait.provenance.model_copy(update={"note": note, "fit_residuals": ()}),
        }
    )


def _score(replay: Replay, robot: RobotDescription, settings: SearchSettings) -> ReplayScore:
    if replay.time.size < 2:
        return ReplayScore(FAILED, 0.0, math.inf, False)
    metrics = replay.metrics()
    passed = all(check.passed for check in replay_checks(replay, robot))
    excess = max(0.0, metrics.lateral_divergence - settings.lateral_limit)
    score = metrics.distance - settings.lateral_weight * excess
    return ReplayScore(
        score if passed else FAILED, metrics.distance, metrics.lateral_divergence, passed
    )


def _variants(settings: SearchSettings) -> list[ModelVariant | None]:
    """The models a candidate is scored on: one per friction asked for, or the robot's own."""
    return [ModelVariant(f"µ {mu}", friction=mu) for mu in settings.frictions] or [None]


def score_gait(gait: GaitFile, robot: RobotDescription, settings: SearchSettings) -> ReplayScore:
    """Replay ``gait`` for ``settings.duration`` s and score it (see the module text): on the
    robot's model, or on each of ``settings.frictions``, keeping the worst."""
    return score_gaits([gait], robot, settings)[0]


def score_gaits(
    gaits: list[GaitFile],
    robot: RobotDescription,
    settings: SearchSettings,
    pool: Executor | None = None,
) -> list[ReplayScore]:
    """:func:`score_gait` of every gait, their replays on ``pool`` (or on
    ``settings.workers`` processes)."""
    variants = _variants(settings)
    jobs = [(gait, settings.duration, v) for gait in gaits for v in variants]
    # A replay that already fails certification's tracking or twist check stops there: it
    # scores FAILED whatever its remainder (the same search to the bit, less physics).
    give_up = functools.partial(replay_prefix_failure, robot)
    replays = replay_population(jobs, robot, settings.workers, pool, give_up)
    scores = [_score(replay, robot, settings) for replay in replays]
    per_gait = len(variants)
    return [
        min(scores[i * per_gait : (i + 1) * per_gait], key=lambda r: r.score)
        for i in range(len(gaits))
    ]


def search(
    gait: GaitFile,
    robot: RobotDescription,
    settings: SearchSettings | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> SearchResult:
    """CMA-ES from ``gait`` (see the module text); ``progress(evaluations, best score)`` after
    each generation.  Raises ValueError on a gait for another robot."""
    settings = settings or SearchSettings()
    if gait.robot.name != robot.name or [j.joint for j in gait.form.joints] != list(
        robot.joint_names
    ):
        raise FitError(f"gait {gait.gait_id!r} is not for {robot.name} in its joint order")
    cma = require("cma")
    started = time.perf_counter()
    c0 = coefficients(gait)
    n = c0.n_joints
    base_id = gait.gait_id

    def make(x: FloatArray) -> GaitFile:
        projected, _ = scale_into_limits(candidate(c0, x, settings), robot)
        note = f"CMA-ES direct search from {base_id} (studio.gaits.search)"
        return gait_with(gait, projected, robot, f"{base_id}-cma", note)

    size = settings.dimensions(n)
    worlds = (
        drawn_worlds(
            settings.steered_worlds,
            settings.world_seed,
            settings.yaw_span,
            settings.capsule_worlds,
        )
        if settings.steered_worlds
        else []
    )

    def scored(gaits: list[GaitFile], pool: Executor | None) -> list[ReplayScore]:
        plain = score_gaits(gaits, robot, settings, pool)
        if not worlds:
            return plain
        assert settings.reference is not None  # SearchSettings checks it
        certifiable = [result.certifiable for result in plain]
        steered = steered_scores(
            gaits,
            certifiable,
            robot,
            worlds,
            settings.reference,
            settings.duration,
            pool,
            settings.block,
        )
        return [
            dataclasses.replace(result, score=held.score, steered=held)
            for result, held in zip(plain, steered, strict=True)
        ]

    options = {
        "seed": settings.seed + 1,  # cma treats 0 as "draw one"
        "maxfevals": settings.budget,
        "verbose": -9,
    }
    if settings.popsize is not None:
        options["popsize"] = settings.popsize
    strategy = cma.CMAEvolutionStrategy(np.zeros(size), settings.sigma, options)
    with contextlib.ExitStack() as stack:
        parallel = settings.workers > 1 or settings.address is not None
        pool = (
            stack.enter_context(work_pool(settings.workers, settings.address)) if parallel else None
        )
        start = scored([make(np.zeros(size))], pool)[0]

        def generation(points: Sequence[FloatArray]) -> list[tuple[FloatArray, ReplayScore]]:
            results = scored([make(x) for x in points], pool)
            return [
                (np.asarray(x, dtype=np.float64), result)
                for x, result in zip(points, results, strict=True)
            ]

        outcome = run_strategy(
            strategy,
            settings.budget,
            generation,
            score=lambda result: result.score,
            rank=lambda result: -result.score,
            start=(np.zeros(size), start),
            progress=progress,
        )
    best_x, best = outcome.best_point, outcome.best
    chosen = make(best_x)
    if isinstance(chosen.duration, float) and chosen.duration != settings.duration:
        # Scored on settings.duration s: the gait runs those, and its certificate covers them
        # (a certificate covers the whole run a file permits; a longer run needs a longer search).
        chosen = parse_gait(dump_gait(chosen.model_copy(update={"duration": settings.duration})))
    certification = certify(chosen, robot, periodic_span(chosen, settings.duration))
    return SearchResult(
        gait=certification.gait,
        certification=certification,
        start=start,
        best=best,
        evaluations=outcome.evaluations,
        wall_s=time.perf_counter() - started,
        history=outcome.history,
    )
