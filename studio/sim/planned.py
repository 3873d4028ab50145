"""Open-loop replays planned in advance: every set-point of the run computed in one numpy pass,
then the physics alone.

An open-loop gait's set-points do not depend on the robot's state after arming: the schedule
(``onboard.schedule``) is a function of time, the ramp-in starts from the pose at arming, and the
guards (envelope, then the rate limit from the cycle before) depend only on the set-points.  So
:func:`run_planned` computes the whole run's phases, targets and guarded set-points first,
each by the same floating-point operations the executor's per-cycle path does, and then steps
the physics through them in ``mujoco.rollout`` calls, with no Python between the steps (the link
centres and actuator forces recorded by sensors); a run that diverges is run again cycle by
cycle to stop where the per-cycle path stops.  :func:`studio.sim.replay.replay_gait`
takes this path for every open-loop replay (no steering, no observer); its per-cycle path gives
the same replay to the bit (``tests/studio/sim/test_planned.py``), at several times the cost.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
from mujoco import rollout

from onboard.guards import setpoint_guards_track
from onboard.schedule import DONE, RAMP_IN, RAMP_OUT, PhaseStepper, RampWindows, smoothstep
from shared.gaiteval import GaitCoefficients, coefficients
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.sim.physics import DIVERGED_JOINT_SPEED, DivergenceError, SnakePhysics

# Command cycles per ``mujoco.rollout`` call: 1,000 at 5 substeps, 54 state and 80 sensor
# numbers a step, hold about 5 MB of recording at a time.
ROLLOUT_CHUNK = 1000

FloatArray = npt.NDArray[np.float64]
# Asked after each ``mujoco.rollout`` call with the run so far, (|set-point − measured|,
# measured), rows as :class:`PlannedRun`'s positions (row 0 at arming, error 0): why the run
# already fails what it is for, or None to go on.  It must judge only what more cycles cannot
# mend (a sustained error already past its limit), so a run it stops would have failed anyway.
GiveUp = Callable[[FloatArray, FloatArray], str | None]


@dataclass(frozen=True)
class Plan:
    """A run's schedule, one row per command cycle (the cycle at instant ``t``)."""

    t: FloatArray  # (T,) s since the ramp-in began
    phase: npt.NDArray[np.str_]  # (T,) RAMP_IN, RUNNING or RAMP_OUT
    target: FloatArray  # (T, J) rad: the command law's set-points, before the guards


def schedule_cycles(
    gait: GaitFile, duration: float, dt: float
) -> Iterator[tuple[float, str, float]]:
    """(t, phase, t_ramp) of every command cycle of a run, at the instants k·dt until the
    schedule is DONE: the executor's sequencing (``PhaseStepper``), for the per-cycle replay and
    for :func:`plan` alike."""
    schedule = PhaseStepper(gait.ramp_in, duration, gait.ramp_out)
    k = 0
    while True:
        t = k * dt
        k += 1
        schedule.step(t)
        if schedule.phase == DONE:
            return
        yield t, schedule.phase, schedule.t_ramp(t)


def plan(
    gait: GaitFile, robot: RobotDescription, duration: float, start: FloatArray, dt: float
) -> Plan:
    """Every cycle's target of ``gait`` from the pose ``start``: the executor's sequencing
    (``PhaseStepper``) and command law (``schedule_target``) at each cycle's instant k·dt."""
    times, phases, ramp_times = zip(*schedule_cycles(gait, duration, dt), strict=True)
    t_all = np.array(times, dtype=np.float64)
    phase = np.array(phases, dtype=np.str_)
    phi = _positions(coefficients(gait), t_all)
    target = phi.copy()  # RUNNING: the gait itself
    windows = RampWindows.for_kinds([j.kind for j in robot.joints])
    t_ramp: Any = np.array(ramp_times, dtype=np.float64)[:, None]  # smoothstep broadcasts it
    rows = phase == RAMP_IN
    if rows.any():  # ramp_in_target, every row in one pass
        s, _ = smoothstep(t_ramp[rows], gait.ramp_in, windows.in_begin, windows.in_end)
        target[rows] = (1 - s) * start + s * phi[rows]
    rows = phase == RAMP_OUT
    if rows.any():  # ramp_out_target
        s, _ = smoothstep(t_ramp[rows], gait.ramp_out, windows.out_begin, windows.out_end)
        target[rows] = (1 - s) * phi[rows]
    return Plan(t_all, phase, target)


def _positions(c: GaitCoefficients, t: FloatArray) -> FloatArray:
    """φ at every instant of ``t``, (time, joint): ``gaiteval``'s per-instant sum (the executor's
    and ``replay_gait``'s floats), for all instants at once."""
    theta = c.angular_frequency * t[:, None, None] + c.phase
    positions: FloatArray = c.offset + (c.amplitude * np.sin(theta)).sum(axis=2)
    return positions


@dataclass(frozen=True)
class PlannedRun:
    """What :func:`run_planned` did, one row per command cycle commanded (row 0: at arming)."""

    time: FloatArray  # (T + 1,) s
    phase: npt.NDArray[np.str_]  # (T,) the cycles' phases
    setpoint: FloatArray  # (T, J) rad, after the guards
    position: FloatArray  # (T + 1, J) rad, measured
    torque: FloatArray  # (T + 1, J) N·m (row 0: zeros)
    links: FloatArray  # (T + 1, link, 3) m: the link centres
    guard_clamps: int
    diverged: str | None
    # Why the run was stopped short by ``give_up`` (its rows end at the call that told), or None.
    gave_up: str | None = None


def run_planned(
    physics: SnakePhysics,
    gait: GaitFile,
    robot: RobotDescription,
    duration: float,
    chunk: int | None = None,
    give_up: GiveUp | None = None,
) -> PlannedRun:
    """Run ``gait`` open loop on ``physics`` (at rest, as built) for ``duration`` s of gait
    between its ramps: the schedule and guards first (:func:`plan`), then the physics, in
    ``mujoco.rollout`` calls of ``chunk`` command cycles (default :data:`ROLLOUT_CHUNK`; no
    Python between the steps).  A run
    in which MuJoCo warned or the state went non-finite or too fast is run again cycle by cycle
    (:func:`_run_cycles`), which stops at the first cycle whose physics diverged, as the
    per-cycle path does: the same run to the bit either way.  ``give_up`` (:data:`GiveUp`) is
    asked after each call; when it gives a reason the run ends there, ``gave_up`` saying why
    (a search's candidate that already fails its checks needs no more physics)."""
    m, d = physics.model, physics.data
    dt = physics.command_dt
    start = physics.joint_positions()
    schedule = plan(gait, robot, duration, start, dt)
    guards = (physics.envelope, physics.max_rate, dt)
    setpoints, enveloped, limited = setpoint_guards_track(
        physics.setpoint, schedule.target, *guards
    )
    first = (start, d.site_xpos[physics._link_sites].copy())  # row 0: at arming
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state0, kind)
    warmstart0 = d.qacc_warmstart.copy()
    controls = physics.controls(setpoints, physics.setpoint)
    rolled = _roll_out(physics, robot, first, setpoints, controls, chunk or ROLLOUT_CHUNK, give_up)
    if rolled is not None:
        (time, q, tau, links), reason = rolled
        done = len(time) - 1  # cycles run: all of them, unless give_up stopped the run
        return PlannedRun(
            time=time,
            phase=schedule.phase[:done],
            setpoint=setpoints[:done],
            position=q,
            torque=tau,
            links=links,
            guard_clamps=enveloped + limited,
            diverged=None,
            gave_up=reason,
        )
    mujoco.mj_resetData(m, d)  # back to arming (its warnings cleared), for the cycle-by-cycle run
    mujoco.mj_setState(m, d, state0, kind)
    d.qacc_warmstart[:] = warmstart0
    return _run_cycles(
        physics, robot, schedule, setpoints, controls, first, guards, enveloped + limited
    )


def _recording(
    robot: RobotDescription, cycles: int, first: tuple[FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Empty (time, q, τ, link centres) for ``cycles`` cycles after arming, row 0 filled from
    ``first`` (q and the link centres at arming; τ zero)."""
    time = np.empty(cycles + 1)
    q = np.empty((cycles + 1, robot.n_joints))
    tau = np.zeros((cycles + 1, robot.n_joints))
    links = np.empty((cycles + 1, robot.links.count, 3))
    time[0], (q[0], links[0]) = 0.0, first
    return time, q, tau, links


def _roll_out(
    physics: SnakePhysics,
    robot: RobotDescription,
    first: tuple[FloatArray, FloatArray],
    setpoints: FloatArray,
    controls: FloatArray,
    chunk: int,
    give_up: GiveUp | None = None,
) -> tuple[tuple[FloatArray, FloatArray, FloatArray, FloatArray], str | None] | None:
    """((time, q, τ, link centres), None), row 0 at arming (``first``: q and the link centres)
    and one row per cycle after it, of the cycles at ``setpoints`` (sent as ``controls``:
    ``SnakePhysics.controls``, the command law) stepped by ``mujoco.rollout``
    from ``physics``'s state; None when MuJoCo warned, or a cycle ended non-finite or with a
    joint faster than the divergence limit (the caller runs those cycle by cycle).  When
    ``give_up`` gives a reason after a call, the rows end there and the reason comes second.
    The sensors (``physics._add_recording_sensors``) give each cycle's last step's link centres
    and actuator forces, the values the loop reads off the data after the step."""
    m, d = physics.model, physics.data
    n, cycles = physics.substeps_per_command, len(setpoints)
    links_n, joints_n = robot.links.count, robot.n_joints
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    time, q, tau, links = _recording(robot, cycles, first)
    control = np.tile(d.ctrl, (min(chunk, cycles), 1))
    state0 = np.empty(mujoco.mj_stateSize(m, kind))
    qpos_at, qvel_at = 1, 1 + m.nq  # the state vector: time, qpos, qvel, …
    for begin in range(0, cycles, chunk):
        count = min(chunk, cycles - begin)
        control[:count, physics._actuator_index] = controls[begin : begin + count]
        mujoco.mj_getState(m, d, state0, kind)
        state, sensors = rollout.rollout(
            m,
            d,
            state0[None],
            np.repeat(control[:count], n, axis=0)[None],
            initial_warmstart=d.qacc_warmstart[None].copy(),
        )
        if d.warning.number.any():
            return None
        ends = state[0, n - 1 :: n]  # each cycle's last step
        velocity = ends[:, qvel_at : qvel_at + m.nv][:, physics._qvel_index]
        if not np.isfinite(ends).all() or (np.abs(velocity) > DIVERGED_JOINT_SPEED).any():
            return None
        rows = slice(begin + 1, begin + count + 1)
        time[rows] = ends[:, 0]
        q[rows] = ends[:, qpos_at : qpos_at + m.nq][:, physics._qpos_index]
        readings = sensors[0, n - 1 :: n]
        links[rows] = readings[:, : 3 * links_n].reshape(count, links_n, 3)
        tau[rows] = readings[:, 3 * links_n : 3 * links_n + joints_n]
        done = begin + count
        if give_up is not None and done < cycles:
            error = np.zeros((done + 1, joints_n))
            error[1:] = np.abs(setpoints[:done] - q[1 : done + 1])
            reason = give_up(error, q[: done + 1])
            if reason is not None:
                end = done + 1
                return (time[:end], q[:end], tau[:end], links[:end]), reason
    return (time, q, tau, links), None


def _run_cycles(
    physics: SnakePhysics,
    robot: RobotDescription,
    schedule: Plan,
    setpoints: FloatArray,
    controls: FloatArray,
    first: tuple[FloatArray, FloatArray],
    guards: tuple[Any, FloatArray, float],
    clamps: int,
) -> PlannedRun:
    """The run of ``setpoints`` cycle by cycle from ``physics``'s state (row 0: ``first``),
    each cycle checked for divergence as the per-cycle path checks it; stops at the first
    that diverged.  ``clamps``: the guards' count over the whole run."""
    m, d = physics.model, physics.data
    n = physics.substeps_per_command
    cycles = len(setpoints)
    joints, actuators = physics._qpos_index, physics._actuator_index
    sites = physics._link_sites
    time, q, tau, links = _recording(robot, cycles, first)
    ctrl, qpos = d.ctrl, d.qpos
    diverged, done = None, cycles
    for k in range(cycles):
        ctrl[actuators] = controls[k]
        mujoco.mj_step(m, d, nstep=n)
        try:
            physics._check_divergence()
        except DivergenceError as exc:
            diverged, done = str(exc), k
            break
        time[k + 1] = d.time
        q[k + 1] = qpos[joints]
        tau[k + 1] = d.actuator_force[actuators]
        links[k + 1] = d.site_xpos[sites]
    if diverged is not None:  # the guards of the cycles commanded, the diverged one included
        _, enveloped, limited = setpoint_guards_track(
            np.zeros(robot.n_joints), schedule.target[: done + 1], *guards
        )
        clamps = enveloped + limited
    rows = done + 1
    return PlannedRun(
        time=time[:rows],
        phase=schedule.phase[:done],
        setpoint=setpoints[:done],
        position=q[:rows],
        torque=tau[:rows],
        links=links[:rows],
        guard_clamps=clamps,
        diverged=diverged,
    )
