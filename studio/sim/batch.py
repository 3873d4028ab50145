"""Many robots' physics stepped together in native code: the guards over the whole batch in
numpy, every robot's command cycles of one step in one ``mujoco.batch`` call on a few threads.

:class:`PhysicsBatch` keeps each robot's simulation as a row of a ``mujoco.batch.Batch`` (its
own model, so µ may differ per robot): a step's set-points, every command cycle of it, go in as
one control array, and MuJoCo's threads step all robots through them with no Python between the
steps and the GIL released.  Python is paid once per batch: the guards (every robot's every
cycle in one array operation), the tracking watch and the divergence checks run over the batch
axis, and what the task reads after a step (joint angles and rates, link centres, actuator
forces, which links touch the ground) are arrays over the batch, refreshed by MuJoCo after each
call.  MuJoCo's batch steps a row exactly as ``mj_step`` steps an ``MjData``, so a batch moves
every robot as its own :class:`~studio.sim.physics.SnakePhysics` would, to the bit
(``tests/studio/sim/test_batch.py``).

Each robot keeps its :class:`~studio.sim.physics.SnakePhysics` (model, guards), but while it is
in the batch the batch holds its simulation and its bookkeeping (last set-point, clamp counts,
tracking streaks and fault) as arrays over the robots; the two meet only at the hand-overs:
:meth:`PhysicsBatch.load` after the robot was reset (or stepped) on its own,
:meth:`PhysicsBatch.store` before anyone reads the robot's own data or attributes.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt
from mujoco import batch as native

from onboard.guards import envelope_guard, tracking_error_run
from studio.errors import ConfigError
from studio.sim.physics import (
    DIVERGED_JOINT_SPEED,
    WARNING_IDS,
    SnakePhysics,
    divergence_reason,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION  # the rows: state, controls, warm start


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity): one thread or worker each."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class PhysicsBatch:
    """Robots of one description (same joints, command rate and physics step) stepped together.

    ``threads``: how many threads step the physics (None: one per core), the calling thread
    among them.  The members' own ``MjData`` and bookkeeping are set aside: call :meth:`load`
    after resetting a member, :meth:`store` to bring it up to date.  Close the batch (or use it
    as a context manager) to end its threads.

    Per robot, after each step: :attr:`qpos`, :attr:`qvel`, :attr:`time` (the state),
    :attr:`setpoint` (rad), :attr:`envelope_clamps` and :attr:`rate_clamps` (joint-cycles),
    :attr:`tracking_fault` (latched until the robot is reset) and :attr:`last_tracking_error`
    (rad, the largest over the last step's cycles).
    """

    def __init__(self, members: Sequence[SnakePhysics], threads: int | None = None) -> None:
        if not members:
            raise ConfigError("a physics batch needs at least one robot")
        first = members[0]
        for physics in members[1:]:
            if (
                physics.robot.joint_names != first.robot.joint_names
                or physics.command_dt != first.command_dt
                or physics.substeps_per_command != first.substeps_per_command
            ):
                raise ConfigError(
                    "a physics batch's robots must share their joints, command rate and "
                    "physics step"
                )
        self.members = list(members)
        threads = available_cores() if threads is None else threads
        if threads < 1:
            raise ConfigError(f"threads must be at least 1, got {threads}")
        self.threads = min(threads, len(self.members))
        self.envelope = first.envelope
        self.max_rate = first.max_rate
        self.command_dt = first.command_dt
        self._substeps = first.substeps_per_command
        self._timestep = float(first.model.opt.timestep)
        model = first.model
        # One MjData per robot (persistent): store() hands a robot's whole data back.
        self._batch: native.Batch | None = native.Batch(
            model, len(self.members), nthread=self.threads, persistent=True
        )
        self._batch.set_models([physics.model for physics in self.members])
        self._qpos_index, self._qvel_index = first._qpos_index, first._qvel_index
        self._actuators = first._actuator_index
        # The touch sensors among the recording sensors (studio.sim.physics), one per link.
        touch = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "link_00_touch")
        start = int(model.sensor_adr[touch])
        self._touch = slice(start, start + first.robot.links.count)
        b = self._batch
        self.qpos, self.qvel, self.time = b.bind("qpos"), b.bind("qvel"), b.bind("time")
        self._ctrl = b.bind("ctrl")
        self._site_xpos, self._force = b.bind("site_xpos"), b.bind("actuator_force")
        self._sensors = b.bind("sensordata")
        self._link_sites = first._link_sites
        count, joints = len(self.members), first.robot.n_joints
        self.setpoint = np.zeros((count, joints))
        self.envelope_clamps = np.zeros(count, dtype=np.int64)
        self.rate_clamps = np.zeros(count, dtype=np.int64)
        self.tracking_streak = np.zeros((count, joints), dtype=np.int64)
        self.tracking_fault = np.zeros(count, dtype=bool)
        self.last_tracking_error = np.zeros(count)
        # The robots by their tracking limit and cycles (one group where they share a
        # description's [safety]), each group watched by the executor's own guard.
        groups: dict[tuple[float, int], list[int]] = {}
        for i, physics in enumerate(self.members):
            groups.setdefault(physics._tracking, []).append(i)
        self._tracking_groups: list[tuple[tuple[float, int], slice | IntArray]] = [
            (key, np.array(rows) if len(groups) > 1 else slice(None))  # one: no copies
            for key, rows in groups.items()
        ]
        for i in range(count):
            self.load(i)

    def __len__(self) -> int:
        return len(self.members)

    def __enter__(self) -> PhysicsBatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._batch = None  # its threads end with it

    def _native(self) -> native.Batch:
        if self._batch is None:
            raise RuntimeError("the physics batch is closed")
        return self._batch

    # --- the hand-overs ----------------------------------------------------------------------

    def load(self, index: int) -> None:
        """Take member ``index`` (its ``MjData``, model and bookkeeping, as after its own reset
        or steps) into the batch; its warning counters start from the member's."""
        b, physics, i = self._native(), self.members[index], index
        row = np.empty(b.nstate)
        mujoco.mj_getState(physics.model, physics.data, row, _INTEGRATION)
        b.state[i] = row
        b.warning[i] = [(w.lastinfo, w.number) for w in physics.data.warning]
        b.set_models([member.model for member in self.members])  # µ may have been redrawn
        self.setpoint[i] = physics.setpoint
        self.envelope_clamps[i] = physics.guard_counts.envelope
        self.rate_clamps[i] = physics.guard_counts.rate_limit
        self.tracking_streak[i] = physics._tracking_streak
        self.tracking_fault[i] = physics.tracking_fault
        self.last_tracking_error[i] = physics.last_tracking_error

    def store(self, index: int) -> None:
        """Write member ``index`` back from the batch: its ``MjData`` (state, warm start,
        derived fields and contacts, as its own steps would have left them) and its
        bookkeeping."""
        physics, i = self.members[index], index
        self._native().get_data(i, physics.data)
        physics.setpoint = self.setpoint[i].copy()
        physics.guard_counts.envelope = int(self.envelope_clamps[i])
        physics.guard_counts.rate_limit = int(self.rate_clamps[i])
        physics._tracking_streak = self.tracking_streak[i].copy()
        physics.tracking_fault = bool(self.tracking_fault[i])
        physics.last_tracking_error = float(self.last_tracking_error[i])

    # --- what the task reads after a step ------------------------------------------------------

    def setpoints(self) -> FloatArray:
        """Every robot's last applied set-point, (robot, joint), rad."""
        return self.setpoint.copy()

    def clamps(self) -> IntArray:
        """Every robot's guard clamps so far (envelope and rate limit), joint-cycles."""
        total: IntArray = self.envelope_clamps + self.rate_clamps
        return total

    def joint_positions(self, rows: Sequence[int] | IntArray | slice = slice(None)) -> FloatArray:
        """Measured joint angles, (robot, joint), rad."""
        return np.array(self.qpos[rows][:, self._qpos_index])

    def joint_velocities(self, rows: Sequence[int] | IntArray | slice = slice(None)) -> FloatArray:
        """Measured joint rates, (robot, joint), rad/s."""
        return np.array(self.qvel[rows][:, self._qvel_index])

    def link_positions(self, rows: Sequence[int] | IntArray | slice = slice(None)) -> FloatArray:
        """Every link's centre, (robot, link, 3), m: ``SnakePhysics.link_positions``."""
        return np.array(self._site_xpos[rows][:, self._link_sites])

    def joint_torques(self) -> FloatArray:
        """Actuator torques of the last physics step, (robot, joint), N·m."""
        return np.array(self._force[:, self._actuators])

    def links_in_contact(self, rows: Sequence[int] | IntArray | slice = slice(None)) -> BoolArray:
        """Which links touch the ground, (robot, link): ``SnakePhysics.links_in_contact``, from
        each link's contact sensor."""
        touching: BoolArray = self._sensors[rows][:, self._touch] > 0
        return touching

    # --- the guards over the batch -------------------------------------------------------

    def hold(self, desired: FloatArray, cycles: int) -> list[str | None]:
        """:meth:`SnakePhysics.hold` for every robot: ``desired`` (robot, joint) held over
        ``cycles`` command cycles.  Returns, per robot, why its physics diverged (None: it did
        not); a diverged robot's state is meaningless until it is reset."""
        if cycles < 1:
            raise ValueError(f"cycles must be at least 1, got {cycles}")
        inside = envelope_guard(np.asarray(desired, dtype=np.float64), self.envelope)
        previous = self.setpoints()
        # rate_limit_ramp's closed form, robot by robot in one operation (the same floats).
        reach = np.arange(1, cycles + 1)[:, None] * (self.max_rate * self.command_dt)
        gap = (inside.command - previous)[:, None, :]
        moved = np.minimum(np.maximum(gap, -reach), reach)
        enveloped = np.count_nonzero(inside.clamped, axis=1) * cycles
        limited = np.count_nonzero(moved != gap, axis=(1, 2))
        return self._apply(previous[:, None, :] + moved, enveloped, limited)

    def sweep(self, start: FloatArray, end: FloatArray, cycles: int) -> list[str | None]:
        """:meth:`SnakePhysics.sweep` for every robot: targets moving linearly from ``start`` to
        ``end`` (robot, joint) over ``cycles`` command cycles.  Returns as :meth:`hold`."""
        if cycles < 1:
            raise ValueError(f"cycles must be at least 1, got {cycles}")
        share = (np.arange(1, cycles + 1)[:, None] / cycles)[None]
        start = np.asarray(start, dtype=np.float64)[:, None, :]
        end = np.asarray(end, dtype=np.float64)[:, None, :]
        return self.track(start + (end - start) * share)

    def track(self, targets: FloatArray) -> list[str | None]:
        """One command cycle per target, (robot, cycle, joint), each through the envelope and
        the rate limit from the cycle before (``setpoint_guards_track`` over the batch).
        Returns as :meth:`hold`."""
        inside = envelope_guard(targets, self.envelope)
        step = self.max_rate * self.command_dt
        commands = np.empty_like(inside.command)
        command = self.setpoints()
        for k in range(inside.command.shape[1]):
            command = np.minimum(np.maximum(inside.command[:, k], command - step), command + step)
            commands[:, k] = command
        enveloped = np.count_nonzero(inside.clamped, axis=(1, 2))
        limited = np.count_nonzero(commands != inside.command, axis=(1, 2))
        return self._apply(commands, enveloped, limited)

    # --- the physics in one call -------------------------------------------------------

    def _apply(
        self, setpoints: FloatArray, enveloped: IntArray, limited: IntArray
    ) -> list[str | None]:
        """Every robot's cycles at ``setpoints`` (robot, cycle, joint), in one native call; then
        :meth:`SnakePhysics.apply_setpoints`'s bookkeeping over the batch (tracking watched at
        each cycle's end, divergence once at the end)."""
        b, n = self._native(), self._substeps
        cycles = setpoints.shape[1]
        control = np.repeat(self._ctrl[:, None, :], cycles, axis=1)
        control[:, :, self._actuators] = setpoints
        before = b.warning[:, WARNING_IDS, 1].copy()
        # Where each robot's step ends: a robot whose warnings rise stops stepping there in the
        # batch, and its message gives the time its own steps would have reached.
        ends = self.time + cycles * n * self._timestep
        failed: dict[int, str] = {}
        try:
            recorded = b.rollout(cycles * n, np.repeat(control, n, axis=1), record=("qpos",))
            qpos = recorded["qpos"]
        except native.SimulationError as exc:  # those robots kept their state before the call
            failed = {int(i): f"MuJoCo error: {b.error(int(i))}" for i in exc.ids}
            qpos = np.repeat(self.qpos[:, None, :], cycles * n, axis=1)
        self._watch_tracking(qpos[:, n - 1 :: n][:, :, self._qpos_index], setpoints)
        self.envelope_clamps += enveloped
        self.rate_clamps += limited
        self.setpoint = setpoints[:, -1].copy()
        risen = b.warning[:, WARNING_IDS, 1] > before
        qvel = self.qvel[:, self._qvel_index]
        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        fastest = np.abs(qvel).max(axis=1)
        suspect = risen.any(axis=1) | ~finite | (fastest > DIVERGED_JOINT_SPEED)
        diverged: list[str | None] = [None] * len(self.members)
        for row in np.flatnonzero(suspect):  # the rare case, robot by robot
            i = int(row)
            diverged[i] = divergence_reason(
                risen[i], self.qpos[i], self.qvel[i], self._qvel_index, float(ends[i])
            )
        for i, message in failed.items():
            diverged[i] = message
        return diverged

    def _watch_tracking(self, measured: FloatArray, setpoints: FloatArray) -> None:
        """``SnakePhysics.apply_setpoints``'s watch for every robot, ``measured`` and
        ``setpoints`` (robot, cycle, joint): ``tracking_error_run`` over each group's robots at
        once (their joints side by side), the streaks carried, the fault latched, each robot's
        largest error kept."""
        self.last_tracking_error = np.abs(measured - setpoints).max(axis=(1, 2))
        cycles, joints = measured.shape[1:]
        by_cycle = measured.transpose(1, 0, 2), setpoints.transpose(1, 0, 2)  # (cycle, robot, j)
        for (limit, needed), rows in self._tracking_groups:
            streak, lost, _ = tracking_error_run(
                by_cycle[0][:, rows].reshape(cycles, -1),
                by_cycle[1][:, rows].reshape(cycles, -1),
                limit,
                self.tracking_streak[rows].reshape(-1),
                needed,
            )
            self.tracking_streak[rows] = streak.reshape(-1, joints)
            self.tracking_fault[rows] |= lost.reshape(-1, joints).any(axis=1)
