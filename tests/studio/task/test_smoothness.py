"""Issue 15's levers: the action low-pass, the rate bound, the action-rate and set-point
acceleration penalties, the training physics step, and the selection rule on the product."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from studio.learn.evaluation import Evaluation, distilled_better, policy_better
from studio.sim.physics import SnakePhysics
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import ObservationConfig, ShapingConfig
from studio.task.handmade import ramped_open_loop
from studio.task.line_follow import action_rate_cost, setpoint_acc_cost, shape_setpoint
from studio.task.metrics import SidewindingReport, power_share_below
from studio.task.scripted import open_loop_actions


def test_the_low_pass_answers_a_step_as_a_first_order_filter() -> None:
    config = LineFollowConfig(action_filter_hz=1.5)
    alpha = config.filter_alpha
    assert alpha == pytest.approx(1 - math.exp(-2 * math.pi * 1.5 * 0.05))
    u = np.zeros(3)
    for n in range(1, 30):
        u = shape_setpoint(u, np.ones(3), alpha, None)
        assert u == pytest.approx(np.full(3, 1 - (1 - alpha) ** n))
    assert LineFollowConfig().filter_alpha == 1.0
    assert shape_setpoint(np.zeros(2), np.array([0.3, -2.0]), 1.0, None) == pytest.approx(
        [0.3, -2.0]
    )


def test_the_low_pass_attenuates_a_vibration_and_passes_the_gait() -> None:
    alpha = LineFollowConfig(action_filter_hz=1.5).filter_alpha
    t = 0.05 * np.arange(2000)
    for hz, low, high in ((0.5, 0.9, 1.0), (2.7, 0.3, 0.6)):
        u, out = np.zeros(1), []
        for value in np.sin(2 * math.pi * hz * t):
            u = shape_setpoint(u, np.array([value]), alpha, None)
            out.append(u[0])
        gain = np.abs(np.array(out[1000:])).max()
        assert low < gain < high, (hz, gain)


def test_the_rate_bound_limits_each_step_and_nothing_else() -> None:
    bound = np.array([0.1, 0.2])
    previous = np.array([0.0, 1.0])
    assert shape_setpoint(previous, np.array([0.05, 0.0]), 1.0, bound) == pytest.approx([0.05, 0.8])
    assert shape_setpoint(previous, np.array([-1.0, 1.1]), 1.0, bound) == pytest.approx([-0.1, 1.1])


def test_with_the_rate_bound_the_rate_guard_never_clamps_and_without_it_does() -> None:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(40, 20))
    counts = {}
    for bound in (False, True):
        env = LineFollowEnv("eels", LineFollowConfig(setpoint_hold="linear", rate_bound=bound))
        env.reset(seed=0)
        for a in actions:
            env.step(a)
        counts[bound] = env.physics.guard_counts.rate_limit
    assert counts[False] > 100
    assert counts[True] == 0


def test_action_rate_and_setpoint_acceleration_costs_on_constructed_sequences() -> None:
    assert action_rate_cost(np.array([1.0, -1.0]), np.array([0.0, 0.0])) == 1.0
    assert action_rate_cost(np.full(4, 0.3), np.full(4, 0.3)) == 0.0
    # A ramp has no second difference; a kink has.
    assert setpoint_acc_cost(np.full(3, 2.0), np.full(3, 1.0), np.zeros(3)) == 0.0
    assert setpoint_acc_cost(np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.zeros(2)) == 4.0


def test_the_env_prices_action_changes_and_setpoint_kinks() -> None:
    config = LineFollowConfig(shaping=ShapingConfig(c12_action_rate=2.0, c13_setpoint_acc=3.0))
    env = LineFollowEnv("eels", config)
    env.reset(seed=0)
    n = env.robot.n_joints
    _, _, _, _, info = env.step(np.full(n, 0.5))
    assert info["reward_terms"]["action_rate"] == pytest.approx(-2.0 * 0.25)
    # Set-point / range: 0.5 then 0 from 0: second difference -1 on every joint.
    _, _, _, _, info = env.step(np.zeros(n))
    assert info["reward_terms"]["action_rate"] == pytest.approx(-2.0 * 0.25)
    assert info["reward_terms"]["setpoint_acc"] == pytest.approx(-3.0 * 1.0)
    _, _, _, _, info = env.step(np.zeros(n))
    assert info["reward_terms"]["action_rate"] == 0.0


def test_with_a_filter_the_policy_sees_the_executed_setpoint() -> None:
    env = LineFollowEnv("eels", LineFollowConfig(action_filter_hz=1.0))
    env.reset(seed=0)
    n = env.robot.n_joints
    obs, _, _, _, _ = env.step(np.ones(n))
    seen = obs[2 + n + 2 : 2 + n + 2 + n]  # where the previous action sits without a filter
    assert seen == pytest.approx(np.full(n, env.config.filter_alpha), abs=1e-6)


def test_the_warm_start_targets_make_the_filtered_setpoints_the_hand_made_gait() -> None:
    config = LineFollowConfig(action_filter_hz=1.5, rate_bound=True, rate_share=0.95)
    env = LineFollowEnv("eels", config)
    env.reset(seed=0)
    actions = open_loop_actions(env, ramp_in=4.0)
    executed = []
    for a in actions[:120]:
        env.step(a)
        executed.append(env.last_desired)
    gait = ramped_open_loop(env.robot, config.policy_dt * np.arange(1, 121), 4.0)
    assert np.abs(np.array(executed) - gait).max() < 1e-9


def test_power_share_below_a_cutoff() -> None:
    t = 0.01 * np.arange(3000)
    slow = np.column_stack([np.sin(2 * math.pi * 0.5 * t), np.cos(2 * math.pi * 1.0 * t)])
    fast = np.sin(2 * math.pi * 2.7 * t)[:, None]
    assert power_share_below(slow, 0.01, 2.0) > 0.99
    assert power_share_below(fast, 0.01, 2.0) < 0.01
    assert power_share_below(np.hstack([slow[:, :1], fast]), 0.01, 2.0) == pytest.approx(
        0.5, abs=0.02
    )


def test_a_training_physics_step_changes_the_substeps_only() -> None:
    coarse = LineFollowEnv("eels", LineFollowConfig(physics_dt=0.005)).physics
    exact = SnakePhysics(coarse.robot)
    assert exact.substeps_per_command == 5 and exact.model.opt.timestep == 0.002
    assert coarse.substeps_per_command == 2 and coarse.model.opt.timestep == 0.005
    assert coarse.command_dt == pytest.approx(exact.command_dt)
    with pytest.raises(ValueError, match="whole number"):
        SnakePhysics(exact.robot, timestep=0.003)
    with pytest.raises(ValueError, match="physics_dt"):
        LineFollowConfig(physics_dt=-0.001)


def test_bad_smoothness_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="action_filter_hz"):
        LineFollowConfig(action_filter_hz=-1.0)
    with pytest.raises(ValueError, match="rate_share"):
        LineFollowConfig(rate_share=0.0)
    with pytest.raises(ValueError, match="c12_action_rate"):
        ShapingConfig(c12_action_rate=-0.1)


def _evaluation(passes: bool = True, **changes: object) -> Evaluation:
    report = SidewindingReport(
        travel_angle_deg=80.0 if passes else 10.0,
        travel=20.0,
        mean_contacts=5.0,
        max_link_height=0.2,
        full_rolls=0,
        spectral_concentration=0.9,
        counting_speed=0.7,
        distance=21.0,
        lateral_divergence=0.2,
        max_abs_twist=2.0,
        steps=600,
    )
    base = Evaluation(
        report=report,
        clamp_share=0.0,
        power_below_2hz=0.95,
        draws_pass=True,
        worst_divergence=0.3,
        worst_distance=20.0,
        distilled_certified=True,
        distilled_distance=20.0,
        distilled_ratio=0.95,
        distilled_divergence=0.3,
    )
    return replace(base, **changes)  # type: ignore[arg-type]


def test_the_selection_rule_keeps_the_best_certified_gait_in_the_corridor() -> None:
    good = _evaluation()
    assert distilled_better(good, None)
    # The policy's own rollout must pass the gates; an uncertified gait never wins.
    assert not distilled_better(_evaluation(passes=False), None)
    assert not distilled_better(_evaluation(distilled_certified=False), None)
    # Farther wins among gaits that keep the target divergence...
    farther = _evaluation(distilled_distance=22.0)
    assert distilled_better(farther, good.score())
    assert not distilled_better(good, farther.score())
    # ...but any gait that keeps it beats a farther one that strays (replay or a draw).
    strays = _evaluation(distilled_distance=30.0, distilled_divergence=0.8)
    strays_on_a_draw = _evaluation(distilled_distance=30.0, worst_divergence=0.6)
    assert distilled_better(good, strays.score())
    assert distilled_better(good, strays_on_a_draw.score())
    assert not distilled_better(strays, good.score())
    # Among gaits that stray, the one that strays less wins, however far either goes.
    strays_less = _evaluation(distilled_distance=10.0, distilled_divergence=0.7)
    assert distilled_better(strays_less, strays.score())
    assert not distilled_better(strays, strays_less.score())
    # A tie keeps the kept one.
    assert not distilled_better(_evaluation(), good.score())


def test_the_policy_rule_keeps_the_most_robust_policy_whatever_its_gait_does() -> None:
    good = _evaluation(distilled_divergence=5.0, worst_distance=25.0)  # the formula strays
    assert policy_better(good, None)
    assert policy_better(_evaluation(distilled_certified=False, worst_distance=25.0), None)
    # The nominal rollout and every draw must pass the gates.
    assert not policy_better(_evaluation(passes=False), None)
    assert not policy_better(_evaluation(draws_pass=False), None)
    # Among policies that keep 0.5 m and 21 m on their worst draw, the straighter wins...
    straighter = _evaluation(worst_distance=22.0, worst_divergence=0.2)
    faster = _evaluation(worst_distance=40.0, worst_divergence=0.45)
    assert policy_better(straighter, faster.policy_score())
    assert not policy_better(faster, straighter.policy_score())
    # ...any one that keeps both beats one that strays on a draw, or falls short of 21 m...
    strays = _evaluation(worst_distance=35.0, worst_divergence=0.7)
    short = _evaluation(worst_distance=15.0, worst_divergence=0.1)
    for loser in (strays, short):
        assert policy_better(good, loser.policy_score())
        assert not policy_better(loser, good.policy_score())
    # ...and among those that do not keep them, the one that strays less.
    strays_less = _evaluation(worst_distance=35.0, worst_divergence=0.6)
    assert policy_better(strays_less, strays.policy_score())
    assert not policy_better(_evaluation(worst_distance=25.0), good.policy_score())  # a tie


def test_the_signed_lateral_offset_tells_the_side_and_nothing_else_changes() -> None:
    obs = {}
    for signed in (False, True):
        env = LineFollowEnv(
            "eels",
            LineFollowConfig(
                observation=ObservationConfig(signed_lateral=signed), line_yaw_offset=0.3
            ),
        )
        env.reset(seed=0)
        for _ in range(30):
            o, reward, *_ = env.step(np.full(env.robot.n_joints, 0.2))
        obs[signed] = (o, reward, env._d)
    (plain, r0, d0), (signed_obs, r1, d1) = obs[False], obs[True]
    assert d0 == d1 > 0 and r0 == r1  # the same motion, the same reward
    assert plain[1] == pytest.approx(d0 / 2.0, abs=1e-6)
    assert abs(signed_obs[1]) == pytest.approx(plain[1], abs=1e-6)
    assert np.array_equal(np.delete(plain, 1), np.delete(signed_obs, 1))


@pytest.mark.parametrize(("shift", "sign"), [(0.5, 1.0), (-0.5, -1.0)])
def test_the_signed_lateral_offset_is_positive_left_of_the_line(shift: float, sign: float) -> None:
    import mujoco  # noqa: PLC0415

    env = LineFollowEnv(
        "eels",
        LineFollowConfig(observation=ObservationConfig(signed_lateral=True), line_yaw_offset=0.0),
    )
    env.reset(seed=0)
    env.physics.data.qpos[1] += shift  # the line runs along +x: +y is its left
    mujoco.mj_forward(env.physics.model, env.physics.data)
    env._p, env._d, env._psi = env._measure()
    assert env._lateral() == pytest.approx(sign * 0.5, abs=1e-6)
    assert env._d == pytest.approx(0.5, abs=1e-6)
