"""The paper's line-following task (section 3.1) as a gymnasium environment.

A heading line runs from G_start (the virtual chassis origin at reset) for ``goal_distance``
metres in the direction ``line_yaw_offset`` from the robot's initial body axis (default 90°: a
sidewinder moves broadside).  Each step the policy gives a desired angle for every joint; they go
through the onboard guards at the command rate into the PD actuators (``studio.sim.physics``).

Observation (eq. 7 plus the joint rates the text mentions), float32, each entry clipped to
±``observation_clip``; J joints in robot order:

====================  ==========  ===========================================================
entries               count       meaning (normalisation)
====================  ==========  ===========================================================
p_t                   1           remaining distance to G_end along the line (/ goal_distance)
d_t                   1           distance of the chassis origin from the line (/ corridor)
φ_t                   J           measured joint angles (/ the joint's action range)
ψ_t                   1           angle between the line and chassis axis ``heading_axis``,
                                  taken as an undirected line, in [-π/2, π/2) (/ (π/2))
ψ̇_t                   1           its rate (/ psi_rate_scale rad/s)
a_{t-1}               J           the previous action, already in [-1, 1]
φ̇_t                   J           measured joint rates (/ the joint's set-point rate limit)
sin, cos of phase     2           residual mode only: the hand-made base gait's phase
====================  ==========  ===========================================================

With ``observation = "clock"`` (an option) the observation is only sin, cos of 2π·clock_hz·t
(t from 0 at reset): the policy is a function of the phase, its motion a periodic gait.

Action: (J,) in [-1, 1]; joint set-point = action × range (bend ``bend_action_range``, twist
``twist_action_range``), held over the step's command cycles (``setpoint_hold``: constant, the
paper's zero-order hold, or a linear sweep from the previous step's set-point).  With
``action_mode = "residual"`` (an option, not the paper's formulation) the set-point is instead
the robot's hand-made sidewinder at the step's end plus action × ``residual_range``.

Reward (eq. 5-6), each term also in ``info["reward_terms"]``:
progress ``w (p_{t-1} - p_t) / Δt`` (the decrease of the remaining distance to G_end: the paper
typesets G_start there; this is the intent), safety ``C1 exp(-d²/C2)``, action ``-C3 mean(a²)``,
heading ``C4 exp(-ψ²/C5)``.

Termination: G_end reached (p_t ≤ 0), d_t > corridor, the onboard executor's tracking-error
fault (``terminate_on_tracking_fault``: a gait the robot would refuse), or the physics diverged
(``info["diverged"]`` says why).  Truncation after ``max_steps`` steps.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from onboard.schedule import RampWindows, smoothstep
from shared.chassis import ChassisFrame, roll_increment, virtual_chassis
from shared.robot import RobotDescription, load_robot
from studio.errors import ConfigError
from studio.sim.physics import DivergenceError, SnakePhysics
from studio.task.config import LineFollowConfig
from studio.task.handmade import FREQUENCY_HZ as BASE_FREQUENCY_HZ
from studio.task.handmade import ramped_open_loop

FloatArray = npt.NDArray[np.float64]


def _wrap_half_turn(angle: float) -> float:
    """An angle between undirected lines, in [-π/2, π/2)."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


class LineFollowEnv(gym.Env[npt.NDArray[np.float32], npt.NDArray[np.float32]]):
    """Follow a heading line with any robot description (EELS, SEELS or a TOML path)."""

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        robot: str | RobotDescription = "eels",
        config: LineFollowConfig | None = None,
    ) -> None:
        super().__init__()
        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        self.config = config or LineFollowConfig()
        rate = self.config.command_rate_hz
        if rate is not None and rate != self.robot.control.command_rate_hz:
            raise ConfigError(
                f"command_rate_hz {rate:g}: {self.robot.name} runs at "
                f"{self.robot.control.command_rate_hz:g} Hz only ([control] command_rate_hz)"
            )
        self.physics = SnakePhysics(self.robot, timestep=self.config.physics_dt or None)
        ratio = self.physics.command_rate_hz / self.config.policy_rate_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"the command rate {self.physics.command_rate_hz:g} Hz must be a whole multiple "
                f"of policy_rate_hz {self.config.policy_rate_hz:g}"
            )
        self.commands_per_step = round(ratio)
        joints = self.robot.joints
        self.action_range = np.array(
            [
                self.config.twist_action_range
                if j.kind == "twist"
                else self.config.bend_action_range
                for j in joints
            ]
        )
        self.rate_limits = self.robot.velocity_limits()
        self.torque_limits = self.robot.torque_limits()
        c = self.config
        s = c.shaping
        self._shaping = bool(
            s.c6_contact
            or s.c7_height
            or s.c8_roll
            or s.c9_torque
            or s.c10_tracking
            or s.c11_clamp
            or s.c12_action_rate
            or s.c13_setpoint_acc
        )
        # The most a set-point may move in one policy step under ``rate_bound``, rad.
        self.step_bound = c.rate_share * self.rate_limits * c.policy_dt
        n = self.robot.n_joints
        limit = self.config.observation.clip
        self._base = self._base_setpoints() if c.action_mode == "residual" else None
        self._blend = self._clock_blend() if c.observation.mode == "clock" else None
        extra = 2 if self._base is not None else 0
        size = 2 if c.observation.mode == "clock" else 4 + 3 * n + extra
        self.observation_space = spaces.Box(-limit, limit, shape=(size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._frame: ChassisFrame | None = None
        self._previous_action = np.zeros(n)
        self._steps = 0

    def _base_setpoints(self) -> FloatArray:
        """Residual mode: the hand-made gait's set-points at the end of every step (step i ends
        at t = i·Δt; row 0 is t = 0), blended in from rest as the onboard ramp-in does, rad."""
        c = self.config
        times = c.policy_dt * np.arange(c.max_steps + 1, dtype=np.float64)
        return ramped_open_loop(self.robot, times, c.base_ramp)

    def _clock_blend(self) -> FloatArray:
        """Clock observation: the share of the policy's set-point target reached at the end of
        every step, (step, joint), rising from 0 over ``base_ramp`` s with the onboard ramp-in's
        staged schedule: a policy of the phase alone starts mid-gait, and the robot's executor
        would ramp it in from rest just so."""
        c = self.config
        windows = RampWindows.for_kinds([j.kind for j in self.robot.joints])
        times = c.policy_dt * np.arange(c.max_steps + 1)
        return np.array(
            [smoothstep(t, c.base_ramp, windows.in_begin, windows.in_end)[0] for t in times]
        )

    def _desired(self, a: FloatArray) -> FloatArray:
        """The joint set-points (rad) the next step aims at for the clipped action ``a``:
        the action's target, through the low-pass and the rate bound when they are on."""
        if self._base is None:
            target = np.asarray(a * self.action_range)
            if self._blend is not None:
                target = target * self._blend[min(self._steps + 1, len(self._blend) - 1)]
        else:
            row = min(self._steps + 1, len(self._base) - 1)
            target = np.asarray(self._base[row] + a * self.config.residual_range)
        return shape_setpoint(
            self._previous_desired, target, self.config.filter_alpha, self._step_bound()
        )

    def _step_bound(self) -> FloatArray | None:
        return self.step_bound if self.config.rate_bound else None

    # --- task geometry ---------------------------------------------------------------------

    def _measure(self) -> tuple[float, float, float]:
        """(p, d, ψ) of the current state; updates the continuous chassis frame."""
        self._frame = virtual_chassis(
            self.physics.link_positions(), self.physics.link_masses(), self._frame
        )
        # Plain floats: a handful of 2-D operations cost less than numpy's per-call overhead.
        origin, axes = self._frame.origin, self._frame.axes
        ox, oy = float(origin[0]) - self._start_x, float(origin[1]) - self._start_y
        ux, uy = self._dir_x, self._dir_y
        along = ox * ux + oy * uy
        self._side = oy * ux - ox * uy  # signed: + left of the line, m
        across = abs(self._side)
        ax, ay = float(axes[self.config.heading_axis][0]), float(axes[self.config.heading_axis][1])
        psi = _wrap_half_turn(math.atan2(ux * ay - uy * ax, ux * ax + uy * ay))
        return self.config.goal_distance - along, across, psi

    def _observation(self) -> npt.NDArray[np.float32]:
        c = self.config
        if c.observation.mode == "clock":
            angle = 2 * math.pi * c.observation.clock_hz * self._steps * c.policy_dt
            return np.array([math.sin(angle), math.cos(angle)], dtype=np.float32)
        obs = np.concatenate(
            [
                [self._p / c.goal_distance, self._lateral() / c.corridor],
                self.physics.joint_positions() / self.action_range,
                [self._psi / (math.pi / 2), self._psi_rate / c.observation.psi_rate_scale],
                # With a filter or rate bound the executed set-point is a state of its own:
                # the policy sees it (normalised) where it would see its previous action.
                self._previous_desired / self.action_range
                if c.shapes_setpoints
                else self._previous_action,
                self.physics.joint_velocities() / self.rate_limits,
                self._phase(),
            ]
        )
        clipped: npt.NDArray[np.float32] = np.clip(
            obs, -c.observation.clip, c.observation.clip
        ).astype(np.float32)
        return clipped

    def _lateral(self) -> float:
        """d_t as observed: the distance from the line, or with ``signed_lateral`` the signed
        offset (+ left of the line), so the policy knows which way to steer."""
        return self._side if self.config.observation.signed_lateral else self._d

    def _phase(self) -> list[float]:
        if self._base is None:
            return []
        angle = 2 * math.pi * BASE_FREQUENCY_HZ * self._steps * self.config.policy_dt
        return [math.sin(angle), math.cos(angle)]

    def _info(self) -> dict[str, Any]:
        return {
            "p": self._p,
            "d": self._d,
            "psi": self._psi,
            "distance": self.config.goal_distance - self._p,
            "time": self.physics.time,
            "guard_clamps": self._clamps(),
        }

    def _clamps(self) -> int:
        return self.physics.guard_counts.envelope + self.physics.guard_counts.rate_limit

    def _shaping_terms(
        self, previous_axes: FloatArray | None, clamped: int, a: FloatArray, desired: FloatArray
    ) -> dict[str, float]:
        """The optional terms that keep a learned gait a real sidewinder (all ≤ 0)."""
        c, physics = self.config, self.physics
        s = c.shaping
        terms: dict[str, float] = {}
        if s.c6_contact:
            touching = int(physics.links_in_contact().sum())
            terms["contact"] = -s.c6_contact * max(0, s.min_contacts - touching)
        if s.c7_height:
            highest = float(physics.link_positions()[:, 2].max())
            terms["height"] = -s.c7_height * max(0.0, highest - s.height_limit)
        if s.c8_roll and previous_axes is not None and self._frame is not None:
            terms["roll"] = (
                -s.c8_roll * abs(roll_increment(previous_axes, self._frame.axes)) / (c.policy_dt)
            )
        if s.c9_torque:
            load = physics.joint_torques() / self.torque_limits
            terms["torque"] = -s.c9_torque * float(load @ load) / load.size
        if s.c10_tracking:
            excess = max(0.0, physics.last_tracking_error - s.tracking_free)
            terms["tracking"] = -s.c10_tracking * excess
        if s.c11_clamp:
            share = clamped / (self.commands_per_step * self.robot.n_joints)
            terms["clamp"] = -s.c11_clamp * share
        if s.c12_action_rate:
            terms["action_rate"] = -s.c12_action_rate * action_rate_cost(a, self._previous_action)
        if s.c13_setpoint_acc:
            terms["setpoint_acc"] = -s.c13_setpoint_acc * setpoint_acc_cost(
                desired / self.action_range,
                self._previous_desired / self.action_range,
                self._before_previous_desired / self.action_range,
            )
        return terms

    # --- gymnasium API ---------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        c = self.config
        yaw = float(self.np_random.uniform(-math.pi, math.pi)) if c.randomisation.start_yaw else 0.0
        if c.randomisation.friction_range is not None:
            self.physics.model.geom_friction[:, 0] = self.np_random.uniform(
                *c.randomisation.friction_range
            )
        self.physics.reset(yaw=yaw)
        self._frame = None
        self._frame = virtual_chassis(
            self.physics.link_positions(), self.physics.link_masses(), None
        )
        self.line_start = self._frame.origin[:2].copy()
        heading = yaw + c.line_yaw_offset
        self.line_direction = np.array([math.cos(heading), math.sin(heading)])
        self.line_end = self.line_start + c.goal_distance * self.line_direction
        self._start_x, self._start_y = (float(v) for v in self.line_start)
        self._dir_x, self._dir_y = (float(v) for v in self.line_direction)
        self._p, self._d, self._psi = self._measure()
        self._psi_rate = 0.0
        self._previous_action = np.zeros(self.robot.n_joints)
        self._previous_desired = np.zeros(self.robot.n_joints)
        self._before_previous_desired = np.zeros(self.robot.n_joints)
        self._steps = 0
        self.last_desired = np.zeros(self.robot.n_joints)
        self._last_observation = self._observation()
        return self._last_observation, self._info()

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        c = self.config
        s = c.shaping
        a = np.minimum(np.maximum(np.asarray(action, dtype=np.float64), -1.0), 1.0)
        desired = self._desired(a)
        self.last_desired = desired
        diverged: str | None = None
        clamps_before = self._clamps()
        try:
            if c.setpoint_hold == "linear":
                self.physics.sweep(self._previous_desired, desired, self.commands_per_step)
            else:
                self.physics.hold(desired, self.commands_per_step)
        except DivergenceError as exc:
            diverged = str(exc)
        self._steps += 1
        previous_p, previous_psi = self._p, self._psi
        previous_axes = self._frame.axes if self._frame is not None else None
        if diverged is None:
            self._p, self._d, self._psi = self._measure()
            self._psi_rate = _wrap_half_turn(self._psi - previous_psi) / c.policy_dt
        terms = {
            "progress": c.reward.progress_weight * (previous_p - self._p) / c.policy_dt,
            "safety": c.reward.c1_safety * math.exp(-(self._d**2) / c.reward.c2_safety_width),
            "action": -c.reward.c3_action * float(a @ a) / a.size,
            "heading": c.reward.c4_heading * math.exp(-(self._psi**2) / c.reward.c5_heading_width),
        }
        if self._shaping:
            terms.update(
                self._shaping_terms(previous_axes, self._clamps() - clamps_before, a, desired)
            )
        tracking_fault = s.terminate_on_tracking_fault and self.physics.tracking_fault
        if s.tracking_fault_penalty:
            terms["tracking_fault"] = -s.tracking_fault_penalty if tracking_fault else 0.0
        reward = float(sum(terms.values()))
        self._previous_action = a
        self._before_previous_desired = self._previous_desired
        self._previous_desired = desired
        reached = self._p <= 0.0
        left_corridor = self._d > c.corridor
        terminated = bool(reached or left_corridor or tracking_fault or diverged is not None)
        truncated = bool(not terminated and self._steps >= c.max_steps)
        info = self._info()
        info.update(
            reward_terms=terms,
            reached_goal=reached,
            left_corridor=left_corridor,
            tracking_fault=tracking_fault,
            diverged=diverged,
            step=self._steps,
        )
        if diverged is not None:
            # The state is meaningless now: report the last good observation and no reward.
            reward = 0.0
            info["reward_terms"] = dict.fromkeys(terms, 0.0)
        else:
            self._last_observation = self._observation()
        return self._last_observation, reward, terminated, truncated, info


def shape_setpoint(
    previous: FloatArray, target: FloatArray, alpha: float, step_bound: FloatArray | None
) -> FloatArray:
    """The set-point a policy step executes (rad): ``target`` through a first-order low-pass of
    gain ``alpha`` per step (1: none) from ``previous``, then its change bounded by
    ``step_bound`` rad per joint (None: unbounded)."""
    shaped = previous + alpha * (target - previous) if alpha < 1.0 else target
    if step_bound is not None:
        shaped = previous + np.clip(shaped - previous, -step_bound, step_bound)
    return np.asarray(shaped)


def action_rate_cost(a: FloatArray, previous: FloatArray) -> float:
    """mean((a_t - a_{t-1})²) over the joints (legged_gym's ``action_rate``, per joint)."""
    delta = a - previous
    return float(delta @ delta) / delta.size


def setpoint_acc_cost(u: FloatArray, previous: FloatArray, before: FloatArray) -> float:
    """mean((u_t - 2u_{t-1} + u_{t-2})²) over the joints: the set-point's second difference."""
    second = u - 2.0 * previous + before
    return float(second @ second) / second.size
