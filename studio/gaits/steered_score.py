"""A gait scored as the heading-hold bar judges it: steered, in worlds the model does not know
(``snakegait-studio search --steered-worlds N``).

Why: the plain search scores a formula open-loop on the model's own world, and the fast EELS
formulas it finds hold a line steered in 3 of 10 unknown worlds: they have two cycles 3–5° apart
in travel angle and the steering's own transients pick one (``docs/results.md``, Steering,
2026-12-23).  Scored instead by steered runs in drawn worlds, the search keeps the formulas whose
motion the loop can hold.

A candidate (an uncertified fourier gait) scores, in this order:

1. :data:`NOT_CERTIFIABLE` when its open-loop replay fails certification's replay checks (the
   plain search's score says so);
2. :data:`NOT_STEERABLE` when ``studio.gaits.steering.add_steering`` refuses it (at its
   defaults, the block ``snakegait-studio steer GAIT --robot R`` gives it, unless
   :class:`BlockOptions` say otherwise): a turn not monotone in u, or one way only; with
   ``BlockOptions.certified``, also when certification refuses the block's envelope;
3. otherwise, from one steered run per world (the executor's steering in the studio's replay,
   the IMU at firmware_sim's default errors, ``duration`` s of gait; ``studio.sim.line``), with
   L the largest lateral divergence and r the distance along the line ``reference.span`` s after
   arming over ``reference.distance``:

       term = −max(L − LATERAL_FREE, 0) − DISTANCE_WEIGHT · max(DISTANCE_FREE − r, 0)
       score = mean of the terms + KEPT_BONUS × (worlds with L ≤ BAR_LATERAL and r ≥ BAR_DISTANCE)

   which is the issue's bar (0.5 m, 0.9 of the policy's distance) with a margin inside it, so
   that a candidate on the edge of a world is not scored as safe.

The worlds (:func:`drawn_worlds`): µ and every link's mass drawn as ``steering_hold.py`` draws
them, the line's heading from ``yaw_span`` one world per equal slice of it (its ends are always
represented: the ±15° lines are where formulas fail), the IMU's error seed 100 + the world's
index; ``capsule_worlds`` more after them with the one-link capsules.  Draw them from another
seed than the bar's (``steering_hold.py`` uses 0) to judge the result in worlds the search has
not seen.  Units: m, rad (the span in degrees where named).
"""

from __future__ import annotations

import functools
import json
import math
import tomllib
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from firmware_sim.imu import ImuErrors
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.errors import ConfigError, StudioError
from studio.gaits.certify import bound_checks, steering_checks
from studio.gaits.steering import add_steering
from studio.sim.line import distance_at, run_on_line
from studio.sim.physics import CapsuleKind, ModelVariant, drawn_variant
from studio.task import LineFollowConfig
from studio.task.rollout import file_hash

NOT_CERTIFIABLE = -10.0
NOT_STEERABLE = -9.0
LATERAL_FREE = 0.35  # m of lateral divergence that costs nothing
DISTANCE_FREE = 0.93  # of the reference distance, below which distance costs
DISTANCE_WEIGHT = 3.0  # score per unit of reference distance short of DISTANCE_FREE
KEPT_BONUS = 0.1  # per world within the bar
BAR_LATERAL = 0.5  # m: the heading-hold bar
BAR_DISTANCE = 0.9  # of the policy's distance over its span from rest
IMU_SEED = 100  # + the world's index: each world's IMU errors
ZOO = Path(__file__).resolve().parent.parent / "zoo"


@dataclass(frozen=True)
class Reference:
    """The distance a steered run is measured against: the policy's ``distance`` m over its
    ``span`` s from rest (the nominal world)."""

    distance: float
    span: float
    name: str = ""  # the zoo run it came from, for the reader

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) and v > 0 for v in (self.distance, self.span)):
            raise ConfigError(f"a reference needs a finite distance and span > 0, got {self}")


def policy_reference(gait_hash: str | None, run: Path | None = None) -> Reference | None:
    """The reference of the policy a gait was distilled from: training run ``run``, or the zoo
    run whose policy.zip has ``gait_hash`` (the gait's ``provenance.policy_hash``); None when
    there is none.  Its ``metrics.json`` distance over its ``steps`` at its config's
    ``policy_rate_hz``."""
    if run is None:
        runs = [p.parent for p in sorted(ZOO.glob("*/policy.zip")) if file_hash(p) == gait_hash]
        if not runs:
            return None
        run = runs[0]
    if not (run / "metrics.json").is_file() or not (run / "config.toml").is_file():
        raise ConfigError(f"{run}: not a training run (it needs metrics.json and config.toml)")
    metrics = json.loads((run / "metrics.json").read_text())
    with (run / "config.toml").open("rb") as handle:
        env = tomllib.load(handle).get("env", {})
    rate = float(env.get("policy_rate_hz", LineFollowConfig().policy_rate_hz))
    return Reference(float(metrics["distance"]), float(metrics["steps"]) / rate, run.name)


@dataclass(frozen=True)
class World:
    variant: ModelVariant
    line_offset: float  # rad from the gait's line
    imu_seed: int


def drawn_worlds(
    count: int, seed: int, yaw_span: tuple[float, float], capsule_worlds: int = 0
) -> list[World]:
    """``count`` worlds from ``seed`` (module text); ``yaw_span`` in degrees.  Then
    ``capsule_worlds`` more, drawn the same way from the same stream but with the one-link-long
    capsules (``ModelVariant.capsules = "link"``, ``steering_hold.py --capsules``: the variant
    that moves a formula's travel angle), their lines again one per equal slice of the span; the
    first ``count`` are the same with or without them."""
    low, high = yaw_span
    if count < 1 or capsule_worlds < 0:
        raise ConfigError(f"need ≥ 1 world and ≥ 0 capsule worlds, got {count}, {capsule_worlds}")
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ConfigError(f"need a yaw span low ≤ high, got {yaw_span}")
    rng = np.random.default_rng(seed)
    worlds: list[World] = []
    kinds: tuple[tuple[CapsuleKind, int], ...] = (("overlap", count), ("link", capsule_worlds))
    for kind, many in kinds:
        for slot in range(many):
            index = len(worlds)
            variant = drawn_variant(rng, f"world{index}", kind)
            yaw = low + (high - low) * (slot + rng.uniform(0.0, 1.0)) / many
            worlds.append(World(variant, math.radians(yaw), IMU_SEED + index))
    return worlds


@dataclass(frozen=True)
class BlockOptions:
    """What ``snakegait-studio steer`` is told beyond its defaults, for the block each candidate
    is given (``add_steering``'s ``axis``, ``u_max`` and ``taper``; None: its default).  SEELS
    steers on its yaw joints (``axis="z"``, ``u_max`` 0.13), which its defaults refuse."""

    axis: Literal["y", "z"] | None = None
    u_max: float | None = None
    taper: tuple[float, ...] | None = None
    # Also put each block's envelope through certification's analytic bounds and worst-pattern
    # replays (u = ±u_max, reversing; 3 replays more a candidate), and score a candidate refused
    # there NOT_STEERABLE: without it the search can prefer a formula `steer` then refuses.
    certified: bool = False

    def __post_init__(self) -> None:
        if self.u_max is not None and not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ConfigError(f"a block's u_max must be > 0, got {self.u_max}")


@dataclass(frozen=True)
class SteeredScore:
    score: float
    kept: int  # worlds within the bar
    rows: tuple[tuple[float, float], ...]  # (lateral m, distance / reference) per world
    reason: str | None = None  # why it scored NOT_CERTIFIABLE or NOT_STEERABLE


def steered_score(
    gait: GaitFile,
    certifiable: bool,
    robot: RobotDescription,
    worlds: Sequence[World],
    reference: Reference,
    duration: float,
    block: BlockOptions = BlockOptions(),
) -> SteeredScore:
    """``gait``'s score (module text); ``certifiable``: its open-loop replay passed the checks;
    ``block``: the steering block's options (``steer``'s defaults unless given)."""
    if not certifiable:
        return SteeredScore(NOT_CERTIFIABLE, 0, (), "its open-loop replay fails the checks")
    try:
        steered, _, _ = add_steering(
            gait, robot, u_max=block.u_max, axis=block.axis, taper=block.taper
        )
    except StudioError as error:
        return SteeredScore(NOT_STEERABLE, 0, (), str(error))
    if block.certified:
        failed = [
            check.name
            for check in (*bound_checks(steered, robot), *steering_checks(steered, robot, duration))
            if not check.passed
        ]
        if failed:
            return SteeredScore(
                NOT_STEERABLE, 0, (), "its steering envelope is refused: " + ", ".join(failed)
            )
    terms, rows = [], []
    for world in worlds:
        held = run_on_line(
            steered,
            robot,
            True,
            world.line_offset,
            world.variant,
            duration,
            imu=ImuErrors(seed=world.imu_seed),
        )
        along = distance_at(held.replay, world.line_offset, reference.span)
        ratio = along / reference.distance
        lateral = held.lateral_max
        terms.append(
            -max(lateral - LATERAL_FREE, 0.0) - DISTANCE_WEIGHT * max(DISTANCE_FREE - ratio, 0.0)
        )
        rows.append((lateral, ratio))
    kept = sum(lateral <= BAR_LATERAL and ratio >= BAR_DISTANCE for lateral, ratio in rows)
    return SteeredScore(float(np.mean(terms)) + KEPT_BONUS * kept, kept, tuple(rows))


def steered_scores(
    gaits: Sequence[GaitFile],
    certifiable: Sequence[bool],
    robot: RobotDescription,
    worlds: Sequence[World],
    reference: Reference,
    duration: float,
    pool: Executor | None = None,
    block: BlockOptions = BlockOptions(),
) -> list[SteeredScore]:
    """:func:`steered_score` of every gait, one job per gait on ``pool`` (or here)."""
    job = functools.partial(
        steered_score,
        robot=robot,
        worlds=worlds,
        reference=reference,
        duration=duration,
        block=block,
    )
    if pool is None:
        return [job(gait, ok) for gait, ok in zip(gaits, certifiable, strict=True)]
    return list(pool.map(job, gaits, certifiable))
