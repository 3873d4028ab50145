"""The line-following task over a batch of robots: one numpy pass per step for all of them.

:class:`LineFollowBatch` steps ``N`` :class:`~studio.task.line_follow.LineFollowEnv` copies as
one: the set-points, the guards (``studio.sim.batch``), the virtual chassis, the observations and
every reward term are computed over the batch axis; the physics of every copy runs in one native
``mujoco.batch`` call per step, on a few threads.  The
single-robot env stays the reference: reset is its own (once an episode), and a batch step gives
the same states, rewards and observations as stepping each copy (``tests/studio/task/
test_batch.py``: 1e-12 on the float64 figures, bit for bit on the physics).

Between resets the batch owns the task state (the chassis frame, the previous actions, the
step count) and the physics state; :meth:`LineFollowBatch.sync` writes both back into a copy,
for whoever reads the copy's attributes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from shared.chassis import DEGENERATE, ChassisFrame, virtual_chassis
from studio.errors import ConfigError
from studio.sim.batch import PhysicsBatch
from studio.task.handmade import FREQUENCY_HZ as BASE_FREQUENCY_HZ
from studio.task.line_follow import LineFollowEnv, shape_setpoint

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def _wrap_half_turn(angle: FloatArray) -> FloatArray:
    """Angles between undirected lines, in [-π/2, π/2) (``line_follow._wrap_half_turn``)."""
    wrapped: FloatArray = (angle + math.pi / 2) % math.pi - math.pi / 2
    return wrapped


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross products of (n, 3) arrays, by ``shared.chassis._cross``'s formula."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=1)


class LineFollowBatch:
    """``envs`` (one robot description and one config) stepped together.

    ``threads``: the physics threads (None: one per core).  ``step`` takes actions (env, joint)
    and returns observations (env, obs) float32, rewards (env,), terminated, truncated and one
    info dict per env, as each copy's ``step`` would.  A copy whose episode ended is reset with
    :meth:`reset` before it steps again.
    """

    def __init__(self, envs: Sequence[LineFollowEnv], threads: int | None = None) -> None:
        if not envs:
            raise ConfigError("a batch needs at least one env")
        first = envs[0]
        for env in envs[1:]:
            if env.config != first.config or env.robot != first.robot:
                raise ConfigError("a batch's envs must share one robot description and config")
        self.envs = list(envs)
        self.config = first.config
        self.physics = PhysicsBatch([env.physics for env in self.envs], threads)
        n, joints = len(self.envs), first.robot.n_joints
        self.action_range = first.action_range
        self.rate_limits = first.rate_limits
        self.torque_limits = first.torque_limits
        self._link_masses = first.physics.link_masses()
        self._weight_sum = self._link_masses.sum()
        self._shaping = first._shaping
        self._links = first.robot.links.count
        self.points = np.zeros((n, self._links, 3))
        # The task state of every copy, loaded from it at each reset.
        self.steps = np.zeros(n, dtype=np.int64)
        self.p, self.d, self.psi = np.zeros(n), np.zeros(n), np.zeros(n)
        self.side, self.psi_rate = np.zeros(n), np.zeros(n)
        self.start = np.zeros((n, 2))
        self.direction = np.zeros((n, 2))
        self.axes = np.zeros((n, 3, 3))
        self.origin = np.zeros((n, 3))
        self.singular = np.zeros((n, 3))
        self.previous_action = np.zeros((n, joints))
        self.previous_desired = np.zeros((n, joints))
        self.before_previous_desired = np.zeros((n, joints))
        size = first.observation_space.shape or ()
        self.last_observation = np.zeros((n, *size), dtype=np.float32)
        self._loaded = np.zeros(n, dtype=bool)

    def __len__(self) -> int:
        return len(self.envs)

    def close(self) -> None:
        self.physics.close()
        for env in self.envs:
            env.close()

    # --- reset: the copy's own ---------------------------------------------------------------

    def reset(
        self, index: int, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Reset copy ``index`` by its own ``reset`` and load its state into the batch."""
        env = self.envs[index]
        observation, info = env.reset(seed=seed, options=options)
        self._load(index)
        return observation, info

    def _load(self, i: int) -> None:
        env = self.envs[i]
        frame = env._frame
        assert frame is not None
        self.physics.load(i)
        self.steps[i] = env._steps
        self.p[i], self.d[i], self.psi[i] = env._p, env._d, env._psi
        self.side[i], self.psi_rate[i] = env._side, env._psi_rate
        self.start[i] = env._start_x, env._start_y
        self.direction[i] = env._dir_x, env._dir_y
        self.axes[i], self.origin[i] = frame.axes, frame.origin
        self.singular[i] = frame.singular_values
        self.previous_action[i] = env._previous_action
        self.previous_desired[i] = env._previous_desired
        self.before_previous_desired[i] = env._before_previous_desired
        self.last_observation[i] = env._last_observation
        self._loaded[i] = True

    def sync(self, index: int) -> None:
        """Write the batch's task and physics state of copy ``index`` back into the copy."""
        env, i = self.envs[index], index
        self.physics.store(i)
        env._steps = int(self.steps[i])
        env._p, env._d, env._psi = float(self.p[i]), float(self.d[i]), float(self.psi[i])
        env._side, env._psi_rate = float(self.side[i]), float(self.psi_rate[i])
        env._frame = ChassisFrame(
            origin=self.origin[i].copy(),
            axes=self.axes[i].copy(),
            singular_values=self.singular[i].copy(),
        )
        env._previous_action = self.previous_action[i].copy()
        env._previous_desired = self.previous_desired[i].copy()
        env._before_previous_desired = self.before_previous_desired[i].copy()
        env.last_desired = self.previous_desired[i].copy()
        env._last_observation = self.last_observation[i].copy()

    # --- one step for all ------------------------------------------------------------------

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], FloatArray, BoolArray, BoolArray, list[dict[str, Any]]]:
        if not self._loaded.all():
            raise RuntimeError("reset every env of the batch before stepping it")
        c, first = self.config, self.envs[0]
        a = np.minimum(np.maximum(np.asarray(actions, dtype=np.float64), -1.0), 1.0)
        desired = self._desired(a)
        clamps_before = self._clamps()
        cycles = first.commands_per_step
        if c.setpoint_hold == "linear":
            diverged = self.physics.sweep(self.previous_desired, desired, cycles)
        else:
            diverged = self.physics.hold(desired, cycles)
        self.steps += 1
        alive = np.array([reason is None for reason in diverged])
        previous_p, previous_psi = self.p.copy(), self.psi.copy()
        previous_axes = self.axes.copy()
        self._measure(alive)
        self.psi_rate = np.where(
            alive, _wrap_half_turn(self.psi - previous_psi) / c.policy_dt, self.psi_rate
        )
        terms: dict[str, FloatArray] = {
            "progress": c.reward.progress_weight * (previous_p - self.p) / c.policy_dt,
            "safety": c.reward.c1_safety * np.exp(-(self.d**2) / c.reward.c2_safety_width),
            "action": -c.reward.c3_action * np.einsum("ij,ij->i", a, a) / a.shape[1],
            "heading": c.reward.c4_heading * np.exp(-(self.psi**2) / c.reward.c5_heading_width),
        }
        if self._shaping:
            terms.update(
                self._shaping_terms(
                    previous_axes, self._clamps() - clamps_before, a, desired, alive
                )
            )
        tracking_fault = self.physics.tracking_fault & c.shaping.terminate_on_tracking_fault
        if c.shaping.tracking_fault_penalty:
            terms["tracking_fault"] = np.where(
                tracking_fault, -c.shaping.tracking_fault_penalty, 0.0
            )
        reward = sum(terms.values(), np.zeros(len(self)))
        self.previous_action = a
        self.before_previous_desired = self.previous_desired
        self.previous_desired = desired
        reached = self.p <= 0.0
        left_corridor = self.d > c.corridor
        terminated = reached | left_corridor | tracking_fault | ~alive
        truncated = ~terminated & (self.steps >= c.max_steps)
        reward = np.where(alive, reward, 0.0)
        if alive.any():
            rows = np.flatnonzero(alive)
            self.last_observation[rows] = self._observation(rows)
        infos = self._infos(terms, reached, left_corridor, tracking_fault, diverged, alive)
        return self.last_observation.copy(), reward, terminated, truncated, infos

    def _desired(self, a: FloatArray) -> FloatArray:
        """``LineFollowEnv._desired`` over the batch."""
        first, c = self.envs[0], self.config
        if first._base is None:
            target = a * self.action_range
            if first._blend is not None:
                rows = np.minimum(self.steps + 1, len(first._blend) - 1)
                target = target * first._blend[rows]
        else:
            rows = np.minimum(self.steps + 1, len(first._base) - 1)
            target = first._base[rows] + a * c.residual_range
        # shape_setpoint is elementwise: the single env's own function, row by row at once
        return shape_setpoint(self.previous_desired, target, c.filter_alpha, first._step_bound())

    def _clamps(self) -> npt.NDArray[np.int64]:
        return self.physics.clamps()

    def _measure(self, alive: BoolArray) -> None:
        """(p, d, ψ) and the continuous chassis frame of every live copy (the link centres are
        kept in ``self.points`` for the shaping terms)."""
        rows: slice | npt.NDArray[np.int64]
        if alive.all():  # the usual case: whole arrays, no fancy indexing
            rows = slice(None)
        else:
            rows = np.flatnonzero(alive)
            if not rows.size:
                return
        points = self.physics.link_positions(rows)
        if not math.isfinite(points.sum()):
            raise ValueError("points hold NaN or inf")
        self.points = points
        origin = self._link_masses @ points / self._weight_sum  # the reference's own floats
        centred = points - origin[:, None, :]
        eigenvalues, eigenvectors = np.linalg.eigh(np.swapaxes(centred, 1, 2) @ centred)
        singular = np.sqrt(np.maximum(eigenvalues[:, ::-1], 0.0))
        gaps = -np.diff(singular, axis=1) / np.maximum(singular[:, :1], 1e-12)
        previous = self.axes[rows]
        # The usual case (``_continued_axes`` with both singular gaps clear): the eigenvectors
        # signed to agree with the previous frame, axis 2 their cross product.
        axis0, axis1 = eigenvectors[:, :, 2], eigenvectors[:, :, 1]
        axis0 = axis0 * np.where((axis0 * previous[:, 0]).sum(axis=1) < 0, -1.0, 1.0)[:, None]
        axis1 = axis1 * np.where((axis1 * previous[:, 1]).sum(axis=1) < 0, -1.0, 1.0)[:, None]
        axes = np.stack((axis0, axis1, _cross(axis0, axis1)), axis=1)
        degenerate = np.flatnonzero((gaps <= DEGENERATE).any(axis=1))
        for k in degenerate:  # a degenerate shape: the reference's own branches
            i = k if isinstance(rows, slice) else rows[k]
            before = ChassisFrame(self.origin[i], previous[k], self.singular[i])
            frame = virtual_chassis(points[k], self._link_masses, before)
            axes[k], origin[k], singular[k] = frame.axes, frame.origin, frame.singular_values
        self.axes[rows], self.origin[rows], self.singular[rows] = axes, origin, singular
        offset = origin[:, :2] - self.start[rows]
        direction = self.direction[rows]
        ux, uy = direction[:, 0], direction[:, 1]
        side = offset[:, 1] * ux - offset[:, 0] * uy
        self.side[rows] = side
        self.p[rows] = self.config.goal_distance - (offset[:, 0] * ux + offset[:, 1] * uy)
        self.d[rows] = np.abs(side)
        heading = axes[:, self.config.heading_axis]
        ax, ay = heading[:, 0], heading[:, 1]
        self.psi[rows] = _wrap_half_turn(np.arctan2(ux * ay - uy * ax, ux * ax + uy * ay))

    def _observation(self, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.float32]:
        c = self.config
        steps = self.steps[rows]
        if c.observation.mode == "clock":
            angle = 2 * math.pi * c.observation.clock_hz * steps * c.policy_dt
            return np.stack((np.sin(angle), np.cos(angle)), axis=1).astype(np.float32)
        lateral = self.side[rows] if c.observation.signed_lateral else self.d[rows]
        positions = self.physics.joint_positions(rows)
        velocities = self.physics.joint_velocities(rows)
        previous = (
            self.previous_desired[rows] / self.action_range
            if c.shapes_setpoints
            else self.previous_action[rows]
        )
        parts = [
            (self.p[rows] / c.goal_distance)[:, None],
            (lateral / c.corridor)[:, None],
            positions / self.action_range,
            (self.psi[rows] / (math.pi / 2))[:, None],
            (self.psi_rate[rows] / c.observation.psi_rate_scale)[:, None],
            previous,
            velocities / self.rate_limits,
        ]
        if self.envs[0]._base is not None:
            angle = 2 * math.pi * BASE_FREQUENCY_HZ * steps * c.policy_dt
            parts += [np.sin(angle)[:, None], np.cos(angle)[:, None]]
        obs = np.concatenate(parts, axis=1)
        clipped: npt.NDArray[np.float32] = np.clip(
            obs, -c.observation.clip, c.observation.clip
        ).astype(np.float32)
        return clipped

    def _shaping_terms(
        self,
        previous_axes: FloatArray,
        clamped: npt.NDArray[np.int64],
        a: FloatArray,
        desired: FloatArray,
        alive: BoolArray,
    ) -> dict[str, FloatArray]:
        """``LineFollowEnv._shaping_terms`` over the batch (0 for a diverged copy)."""
        c, first = self.config, self.envs[0]
        s = c.shaping
        joints = a.shape[1]
        live = np.flatnonzero(alive)
        terms: dict[str, FloatArray] = {}
        if s.c6_contact:
            touching = np.zeros(len(self))
            touching[live] = self._links_touching(live)
            terms["contact"] = -s.c6_contact * np.maximum(0.0, s.min_contacts - touching) * alive
        if s.c7_height:
            highest = np.zeros(len(self))
            highest[live] = self.points[:, :, 2].max(axis=1)
            excess = np.maximum(0.0, highest - s.height_limit)
            terms["height"] = -s.c7_height * excess * alive
        if s.c8_roll:
            before, after, long_axis = previous_axes[:, 2], self.axes[:, 2], self.axes[:, 0]
            roll = np.arctan2(
                (_cross(before, after) * long_axis).sum(axis=1), (before * after).sum(axis=1)
            )
            terms["roll"] = -s.c8_roll * np.abs(roll) / c.policy_dt * alive
        if s.c9_torque:
            load = self.physics.joint_torques() / self.torque_limits
            terms["torque"] = -s.c9_torque * (load * load).sum(axis=1) / joints * alive
        if s.c10_tracking:
            worst = self.physics.last_tracking_error
            terms["tracking"] = -s.c10_tracking * np.maximum(0.0, worst - s.tracking_free) * alive
        if s.c11_clamp:
            terms["clamp"] = -s.c11_clamp * (clamped / (first.commands_per_step * joints))
        if s.c12_action_rate:
            delta = a - self.previous_action
            terms["action_rate"] = -s.c12_action_rate * (delta * delta).sum(axis=1) / joints
        if s.c13_setpoint_acc:
            scale = self.action_range
            second = (
                desired / scale
                - 2.0 * (self.previous_desired / scale)
                + self.before_previous_desired / scale
            )
            terms["setpoint_acc"] = -s.c13_setpoint_acc * (second * second).sum(axis=1) / joints
        return terms

    def _links_touching(self, live: npt.NDArray[np.int64]) -> FloatArray:
        """How many links of each live copy touch the ground (``links_in_contact``, from the
        batch's contact sensors)."""
        result: FloatArray = self.physics.links_in_contact(live).sum(axis=1).astype(np.float64)
        return result

    def _infos(
        self,
        terms: dict[str, FloatArray],
        reached: BoolArray,
        left_corridor: BoolArray,
        tracking_fault: BoolArray,
        diverged: list[str | None],
        alive: BoolArray,
    ) -> list[dict[str, Any]]:
        # Whole columns to Python floats at once (per-element conversion is most of the cost).
        names = list(terms)
        stacked = np.stack([terms[name] for name in names], axis=1)
        values = np.where(alive[:, None], stacked, 0.0).tolist()  # a diverged copy: all 0
        columns = zip(
            self.p.tolist(),
            self.d.tolist(),
            self.psi.tolist(),
            (self.config.goal_distance - self.p).tolist(),
            self.physics.time.tolist(),
            self._clamps().tolist(),
            values,
            reached.tolist(),
            left_corridor.tolist(),
            tracking_fault.tolist(),
            diverged,
            self.steps.tolist(),
            strict=True,
        )
        return [
            {
                "p": p,
                "d": d,
                "psi": psi,
                "distance": distance,
                "time": t,
                "guard_clamps": clamps,
                "reward_terms": dict(zip(names, row, strict=True)),
                "reached_goal": goal,
                "left_corridor": left,
                "tracking_fault": fault,
                "diverged": reason,
                "step": step,
            }
            for p, d, psi, distance, t, clamps, row, goal, left, fault, reason, step in columns
        ]
