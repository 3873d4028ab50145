"""Warm start for PPO: behaviour cloning of an open-loop gait, an opt-in curriculum.

The policy keeps the paper's formulation (observation → joint set-points, the same env and
reward); only its initial weights change.  Demonstrations are collected in the line-following env
itself: each episode drives the robot with the open-loop gait (``studio.task.handmade``) from a
random phase, ramped in from rest like the onboard ramp-in, with Gaussian noise added to the
*executed* action while the label stays the clean gait action (DART-style noise injection, so the
clone sees and corrects the states its own errors lead to). The actor's mean is fitted to the labels
by least squares and the critic to the episodes' discounted returns, so PPO starts from a moving
gait with a value function that knows it.

Selected by ``[train] warm_start = "handmade"`` (the hand-made gait) or ``"gait"`` (the gait
file ``warm_start_gait``: a distilled or searched gait, evaluated by the shared evaluator); the
default ``"none"`` is PPO from scratch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from shared.gaiteval import coefficients, common_period
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.errors import FitError
from studio.extras import require
from studio.task import LineFollowConfig, LineFollowEnv
from studio.task.config import SCRIPTED_RAMP
from studio.task.handmade import FREQUENCY_HZ, gait_setpoints
from studio.task.scripted import open_loop_actions

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Demonstrations:
    observations: npt.NDArray[np.float32]  # (sample, observation)
    actions: FloatArray  # (sample, joint): the clean gait action, in [-1, 1]
    returns: FloatArray  # (sample,): discounted return from that step on


def collect_demonstrations(
    robot: str | RobotDescription,
    config: LineFollowConfig,
    episodes: int,
    noise: float,
    gamma: float,
    seed: int = 0,
    ramp_in: float = SCRIPTED_RAMP,
    gait: GaitFile | None = None,
) -> Demonstrations:
    """``episodes`` noisy open-loop episodes of the env running ``gait`` (default: the hand-made
    one); labels are the noise-free actions, blended in from the zero pose over ``ramp_in`` s
    (``onboard.schedule.smoothstep``).  With the clock observation every episode starts at
    phase 0 with no blend (see the code).  Raises ValueError on a gait of another robot, one
    with no period, or (clock) one whose period is not the clock's."""
    env = LineFollowEnv(robot, config)
    rng = np.random.default_rng(seed)
    clock = config.observation.mode == "clock"
    period = demonstration_period(env.robot, gait)
    if clock and not _whole_periods(1.0 / config.observation.clock_hz, period):
        raise FitError(
            f"the warm start's gait repeats every {period!r} s, and 1/clock_hz (clock_hz = "
            f"{config.observation.clock_hz!r} Hz) must be a whole number of those: the labels "
            "must be a function of the clock's phase"
        )
    if clock:
        # A policy of the phase alone: the gait from phase 0, with no ramp in the labels (one
        # phase cannot have two); the env blends the clock policy's set-points in from rest.
        ramp_in = 0.0
    setpoints = None if gait is None else gait_setpoints(gait)
    observations: list[npt.NDArray[np.float32]] = []
    actions: list[FloatArray] = []
    returns: list[float] = []
    for episode in range(episodes):
        # Each episode starts at a random phase of the gait (the clock's always at phase 0).
        offset = float(rng.uniform(0.0, period)) if episode and not clock else 0.0
        labels = open_loop_actions(env, ramp_in, offset, setpoints)
        obs, _ = env.reset(seed=seed + episode)
        rewards: list[float] = []
        for label in labels:
            observations.append(obs)
            actions.append(label)
            executed = label + noise * rng.standard_normal(label.shape)
            obs, reward, terminated, truncated, _ = env.step(executed)
            rewards.append(reward)
            if terminated or truncated:
                break
        running = 0.0
        discounted: list[float] = []
        for reward in reversed(rewards):
            running = reward + gamma * running
            discounted.append(running)
        returns.extend(reversed(discounted))
    return Demonstrations(
        np.asarray(observations, dtype=np.float32), np.asarray(actions), np.asarray(returns)
    )


def demonstration_period(robot: RobotDescription, gait: GaitFile | None) -> float:
    """The period (s) of the demonstrated gait: the hand-made one's, or ``gait``'s exact one.
    Raises ValueError on a gait for another robot or joint order, or with no period."""
    if gait is None:
        return 1.0 / FREQUENCY_HZ
    if gait.robot.name != robot.name or [j.joint for j in gait.form.joints] != list(
        robot.joint_names
    ):
        raise FitError(f"warm-start gait {gait.gait_id!r} is not for {robot.name}")
    period = common_period(coefficients(gait))
    if period is None:
        raise FitError(f"warm-start gait {gait.gait_id!r} has no period to clone")
    return period


def _whole_periods(span: float, period: float) -> bool:
    ratio = span / period
    return round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9


def clone(
    model: Any, demos: Demonstrations, epochs: int, batch_size: int = 256, seed: int = 0
) -> dict[str, float]:
    """Fit ``model`` (an SB3 PPO with an MLP policy) to ``demos``; returns the final losses."""
    torch = require("torch")
    policy = model.policy
    policy.set_training_mode(True)
    generator = torch.Generator().manual_seed(seed)
    obs = torch.as_tensor(demos.observations)
    act = torch.as_tensor(demos.actions, dtype=torch.float32)
    ret = torch.as_tensor(demos.returns, dtype=torch.float32)
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-3)
    n = obs.shape[0]
    actor_loss = critic_loss = math.nan
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        actor_sum = critic_sum = 0.0
        for start in range(0, n, batch_size):
            index = order[start : start + batch_size]
            mean = policy.get_distribution(obs[index]).distribution.mean
            values = policy.predict_values(obs[index]).squeeze(-1)
            a_loss = torch.mean((mean - act[index]) ** 2)
            c_loss = torch.mean((values - ret[index]) ** 2)
            optimiser.zero_grad()
            (a_loss + 0.1 * c_loss).backward()
            optimiser.step()
            actor_sum += float(a_loss.detach()) * len(index)
            critic_sum += float(c_loss.detach()) * len(index)
        actor_loss, critic_loss = actor_sum / n, critic_sum / n
    policy.set_training_mode(False)
    return {"actor_mse": actor_loss, "critic_mse": critic_loss, "samples": float(n)}
