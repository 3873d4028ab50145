"""The hand-made open-loop gait as actions of the line-following env: a scripted policy.

Used by ``rollout handmade``, the demo's fallback, the warm start's demonstrations and the
physics-step benchmark.  No learning library is imported here (``studio.learn.warmstart`` needs
torch; this does not), so those commands start without it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from studio.task.config import SCRIPTED_RAMP
from studio.task.handmade import SetpointFn, ramped_open_loop
from studio.task.line_follow import LineFollowEnv

FloatArray = npt.NDArray[np.float64]


def open_loop_actions(
    env: LineFollowEnv, ramp_in: float, offset: float = 0.0, gait: SetpointFn | None = None
) -> FloatArray:
    """The action for every step of an episode that runs ``gait`` (default: the hand-made
    one), (step, joint): step i ends at t = i·Δt and commands the gait at ``offset + t``,
    blended in from the resting pose over ``ramp_in`` s as the onboard ramp-in does (no
    start-up jump)."""
    steps = env.config.policy_dt * np.arange(1, env.config.max_steps + 1, dtype=np.float64)
    setpoints = ramped_open_loop(env.robot, steps, ramp_in, offset, gait)
    alpha = env.config.filter_alpha
    if alpha < 1.0 and env.config.action_mode == "absolute":
        # The action low-pass lags what it is given: give it the target whose filtered value
        # is the gait (the filter inverted, from rest), so the executed set-points are the gait.
        # A clock policy's label must be one per phase: invert against the gait itself.
        first = (
            ramped_open_loop(env.robot, steps[:1] - env.config.policy_dt, ramp_in, offset, gait)
            if env.config.observation.mode == "clock"
            else np.zeros((1, setpoints.shape[1]))
        )
        before = np.vstack([first, setpoints[:-1]])
        setpoints = (setpoints - (1.0 - alpha) * before) / alpha
    return np.asarray(np.clip(setpoints / env.action_range, -1.0, 1.0))


def handmade_policy(
    env: LineFollowEnv, ramp_in: float = SCRIPTED_RAMP
) -> Callable[[object], FloatArray]:
    """The hand-made gait as a policy of ``env``, for one episode from reset
    (:func:`open_loop_actions` in turn; the last one is held past the episode's length)."""
    actions, step = open_loop_actions(env, ramp_in), [0]

    def act(observation: object) -> FloatArray:
        step[0] += 1
        action: FloatArray = actions[min(step[0], len(actions)) - 1]
        return action

    return act
