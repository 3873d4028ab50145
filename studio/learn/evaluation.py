"""Training evaluations: the policy's deterministic rollouts and the gait it distils into, and the
rules that keep the best policy.

The product of the studio is a certified formula, so an evaluation scores what that formula does
(``[train] select_on = "distilled"``): the nominal rollout (the description's own model: its
physics step whatever step training used, its friction, no start yaw) is distilled (fourier, K
harmonics of one fundamental), certified and replayed by :mod:`studio.gaits.pipeline`;
``eval_draws`` more rollouts draw friction µ from the experiment's ``friction_range`` (U(0.8, 1.2)
when it draws none) and the start yaw (:func:`draw_config`), and the policy is judged on the
*worst* of them (a gait that only keeps the line on one draw is no gait).  The
smoothness figures are recorded too: the share of guard-clamped joint-cycles, and the share of
the set-points' power below 2 Hz.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from studio.gaits.pipeline import DEFAULT_K, distil
from studio.sim.physics import FRICTION_SPAN
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import RandomisationConfig
from studio.task.metrics import SidewindingReport, power_share_below
from studio.task.rollout import Rollout, record_rollout, rollout_report

LOW_POWER_HZ = 2.0
TARGET_DIVERGENCE = 0.5  # m: the lateral divergence a kept policy aims to stay within
TARGET_DISTANCE = 21.0  # m along the line in a 600-step (30 s) episode: 0.7 m/s


@dataclass(frozen=True)
class Evaluation:
    report: SidewindingReport  # the nominal rollout's
    clamp_share: float  # guard-clamped joint-cycles / all joint-cycles, nominal rollout
    power_below_2hz: float  # share of the set-points' power below 2 Hz, nominal rollout
    draws_pass: bool  # every draw passes the sidewinding gates
    worst_divergence: float  # m, the largest lateral divergence over the nominal run and draws
    worst_distance: float  # m, the shortest distance along the line over them
    distilled_certified: bool
    distilled_distance: float  # m along the line, the certified replay (nan if none)
    distilled_ratio: float  # replayed distance / the nominal rollout's distance
    distilled_divergence: float  # m, the replay's lateral divergence

    def row(self) -> dict[str, Any]:
        """The columns this evaluation adds to the learning curve."""
        return {
            "clamp_share": round(self.clamp_share, 4),
            "power_below_2hz": round(self.power_below_2hz, 4),
            "draws_pass": self.draws_pass,
            "worst_divergence": round(self.worst_divergence, 4),
            "worst_distance": round(self.worst_distance, 3),
            "distilled_certified": self.distilled_certified,
            "distilled_distance": round(self.distilled_distance, 3),
            "distilled_ratio": round(self.distilled_ratio, 4),
            "distilled_divergence": round(self.distilled_divergence, 4),
        }

    def score(self) -> tuple[bool, bool, float]:
        """What ``select_on = "distilled"`` maximises, in order: a certified gait; one that
        keeps the target divergence (its replay and every policy draw); then, among those
        that keep it, the replayed distance, and among those that do not, the smaller of the
        two divergences' larger (a gait that strays less is the better product)."""
        worst = max(self.distilled_divergence, self.worst_divergence)
        keeps = worst <= TARGET_DIVERGENCE
        if not self.distilled_certified:
            return False, False, -math.inf
        return True, keeps, self.distilled_distance if keeps else -worst

    def policy_score(self) -> tuple[bool, bool, float]:
        """What ``select_on = "policy"`` maximises, in order: every rollout (nominal and
        draws) passes the sidewinding gates; the worst of them keeps the target divergence and
        covers the target distance; then the smaller worst divergence (past the distance
        target speed buys nothing, margin on the line does: a rule that preferred the faster
        keeper kept a 0.45 m policy over a 0.36 m one).  The policy's robustness, for a robot
        whose open-loop formula cannot hold the line whatever the policy (EELS): the
        distillation columns are still recorded.  A run whose goal ends episodes short of the
        target distance (SEELS's 20 m) has no keeper: the straightest passing one wins."""
        if not (self.report.passes and self.draws_pass):
            return False, False, -math.inf
        keeps = (
            self.worst_divergence <= TARGET_DIVERGENCE and self.worst_distance >= TARGET_DISTANCE
        )
        return True, keeps, -self.worst_divergence


def distilled_better(new: Evaluation, kept: tuple[bool, bool, float] | None) -> bool:
    """The selection rule on the product: a policy whose own rollout fails the sidewinding
    gates, or whose gait does not certify, never wins; otherwise the higher
    :meth:`Evaluation.score` does (``kept``: the kept one's score; a tie keeps the kept)."""
    if not new.report.passes or not new.distilled_certified:
        return False
    return kept is None or new.score() > tuple(kept)


def policy_better(new: Evaluation, kept: tuple[bool, bool, float] | None) -> bool:
    """The selection rule on the policy's robustness (:meth:`Evaluation.policy_score`): an
    evaluation with a rollout that fails the gates never wins; a tie keeps the kept."""
    if not new.policy_score()[0]:
        return False
    return kept is None or new.policy_score() > tuple(kept)


def _clamp_share(env: LineFollowEnv, rollout: Rollout) -> float:
    cycles = rollout.setpoint.shape[0] * env.robot.n_joints
    counts = env.physics.guard_counts
    return (counts.envelope + counts.rate_limit) / cycles if cycles else math.nan


def draw_config(config: LineFollowConfig) -> LineFollowConfig:
    """The settings of an evaluation's draws: the nominal model, friction from the experiment's
    ``friction_range`` (``studio.sim.physics.FRICTION_SPAN`` when it has none), a random
    start yaw."""
    friction = config.randomisation.friction_range or FRICTION_SPAN
    return replace(
        config.nominal(), randomisation=RandomisationConfig(start_yaw=True, friction_range=friction)
    )


def evaluate_policy(
    act: Callable[[Any], Any],
    robot: str,
    config: LineFollowConfig,
    *,
    seed: int,
    draws: int = 0,
    distil_k: int = DEFAULT_K,
) -> Evaluation:
    """Evaluate the policy ``act`` (observation → action); see the module docstring."""
    exact = config.nominal()
    env = LineFollowEnv(robot, exact)
    rollout = record_rollout(env, act, seed=seed)
    twist = [int(i) for i in env.robot.twist_mask().nonzero()[0]]
    report = rollout_report(rollout, twist)
    clamps = _clamp_share(env, rollout)
    low = power_share_below(rollout.setpoint, env.physics.command_dt, LOW_POWER_HZ)
    worst_divergence, worst_distance, draws_pass = (
        report.lateral_divergence,
        report.distance,
        True,
    )
    drawn = draw_config(config)
    for draw in range(draws):
        r = rollout_report(
            record_rollout(LineFollowEnv(robot, drawn), act, seed=seed + 1 + draw), twist
        )
        worst_divergence = max(worst_divergence, r.lateral_divergence)
        worst_distance = min(worst_distance, r.distance)
        draws_pass = draws_pass and r.passes
    certified, distance, ratio, divergence = False, math.nan, math.nan, math.nan
    if report.distance > 0.5 and rollout.steps > 40:
        # Replayed for the rollout's own duration (as benchmarks/fit_distance.py), so the
        # ratio compares like with like when the rollout ended early.
        span = float(rollout.time[-1])
        result = distil(
            rollout, env.robot, k=distil_k, harmonic=True, duration=span, replay_duration=span
        )
        if result.certification.passed and result.certification.metrics is not None:
            m = result.certification.metrics
            certified, distance, divergence = True, m.distance, m.lateral_divergence
            ratio = m.distance / report.distance
    return Evaluation(
        report=report,
        clamp_share=clamps,
        power_below_2hz=low,
        draws_pass=draws_pass,
        worst_divergence=worst_divergence,
        worst_distance=worst_distance,
        distilled_certified=certified,
        distilled_distance=distance,
        distilled_ratio=ratio,
        distilled_divergence=divergence,
    )


def deterministic_report(
    model: Any, robot: str, config: LineFollowConfig, seed: int
) -> SidewindingReport:
    """Sidewinding metrics of the deterministic rollout of ``model``, at the robot
    description's physics step (whatever step training used)."""
    env = LineFollowEnv(robot, replace(config, physics_dt=0.0))
    rollout = record_rollout(env, lambda obs: model.predict(obs, deterministic=True)[0], seed=seed)
    twist = [int(i) for i in env.robot.twist_mask().nonzero()[0]]
    return rollout_report(rollout, twist)


def is_better(
    speed: float,
    divergence: float,
    best_speed: float,
    best_divergence: float,
    top_speed: float,
    tie: float,
) -> bool:
    """The best-policy rule for a passing evaluation against the kept one.

    ``top_speed`` is the fastest passing evaluation before this one.  Within ``tie`` m/s of
    the fastest (this one included) the smaller lateral divergence wins; a kept policy that
    fell out of that band loses to any evaluation in it; otherwise the faster wins.
    """
    low = max(top_speed, speed) - tie
    if speed < low:
        return False
    if best_speed < low:
        return True
    return divergence < best_divergence
