"""Many robots' physics stepped together: the guards over the whole batch in numpy, the physics
on a few threads.

MuJoCo's ``mj_step`` releases the GIL, so threads that each own a contiguous group of robots
step them in parallel on as many cores; Python is paid once per batch for the guards (every
robot's every command cycle in one array operation), and per robot only for the few lines around
each cycle's ``mj_step`` (set the controls, read the angles), which overlap the other threads'
physics.  Each robot keeps its own :class:`~studio.sim.physics.SnakePhysics` (model, data,
tracking watch, clamp counts), and its cycles run through that robot's own
:meth:`~studio.sim.physics.SnakePhysics.apply_setpoints`: a batch moves every robot exactly as
stepping them one by one does, to the bit (``tests/studio/sim/test_batch.py``).

:func:`physics_rate` measures what the same threads do with no guards and no task around the
physics: the limit a batched env is judged against (``benchmarks/physics_limit.py``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import mujoco
import numpy as np
import numpy.typing as npt

from onboard.guards import envelope_guard
from studio.errors import ConfigError
from studio.sim.physics import DivergenceError, SnakePhysics

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity): one thread or worker each."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _groups(count: int, threads: int) -> list[range]:
    """``count`` robots cut into ``threads`` contiguous, even groups."""
    bounds = [round(k * count / threads) for k in range(threads + 1)]
    return [range(bounds[k], bounds[k + 1]) for k in range(threads)]


class PhysicsBatch:
    """Robots of one description (same joints, command rate and physics step) stepped together.

    ``threads``: how many threads step the physics (None: one per core); the calling thread is
    one of them.  Close the batch (or use it as a context manager) to end the others.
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
        self._groups = _groups(len(self.members), self.threads)
        self._pool = (
            ThreadPoolExecutor(self.threads - 1, thread_name_prefix="physics")
            if self.threads > 1
            else None
        )
        self.envelope = first.envelope
        self.max_rate = first.max_rate
        self.command_dt = first.command_dt

    def __len__(self) -> int:
        return len(self.members)

    def __enter__(self) -> PhysicsBatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def setpoints(self) -> FloatArray:
        """Every robot's last applied set-point, (robot, joint), rad."""
        return np.array([physics.setpoint for physics in self.members])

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

    # --- the physics on the threads ------------------------------------------------------

    def _apply(
        self, setpoints: FloatArray, enveloped: IntArray, limited: IntArray
    ) -> list[str | None]:
        for physics, envelope, rate in zip(self.members, enveloped, limited, strict=True):
            physics.guard_counts.envelope += int(envelope)
            physics.guard_counts.rate_limit += int(rate)
        diverged: list[str | None] = [None] * len(self.members)
        futures: list[Future[None]] = []
        if self._pool is not None:
            futures = [
                self._pool.submit(self._run_group, group, setpoints, diverged)
                for group in self._groups[1:]
            ]
        self._run_group(self._groups[0], setpoints, diverged)
        for future in futures:
            future.result()
        return diverged

    def _run_group(self, group: range, setpoints: FloatArray, diverged: list[str | None]) -> None:
        for i in group:
            try:
                self.members[i].apply_setpoints(setpoints[i])
            except DivergenceError as exc:
                diverged[i] = str(exc)


def physics_rate(batch: PhysicsBatch, steps: int, seconds: float = 2.0) -> float:
    """MuJoCo steps per second, all robots and threads together, of the bare physics: every
    robot stepped ``steps`` physics steps per call (one env step's worth), its controls held,
    on the batch's threads, for at least ``seconds``."""
    members = batch.members

    def run(group: range) -> int:
        for i in group:
            mujoco.mj_step(members[i].model, members[i].data, nstep=steps)
        return len(group) * steps

    pool = ThreadPoolExecutor(batch.threads) if batch.threads > 1 else None
    groups = _groups(len(members), batch.threads)
    done = 0
    start = time.perf_counter()
    try:
        while True:
            if pool is None:
                done += run(groups[0])
            else:
                done += sum(pool.map(run, groups))
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                return done / elapsed
    finally:
        if pool is not None:
            pool.shutdown()
