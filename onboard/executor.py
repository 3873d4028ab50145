"""The certified-gait executor: lifecycle, fixed-rate loop, guards, MIT frames on the bus.

Lifecycle (as ros2_control): ``IDLE → ARMED → RAMP_IN → RUNNING → RAMP_OUT → IDLE``, and
``FAULT`` from any state.  Nothing but zero-gain commands and ``FC`` reaches the bus before ARMED.

Each cycle, on a monotonic deadline clock: drain feedback without blocking; evaluate φ(t), φ̇(t)
for all joints in one call (the shared evaluator's :class:`~shared.gaiteval.GaitClock`, at the
cycle's scheduled instant); blend for the ramps; guards (envelope, rate
limit); fault checks (stale feedback, tracking error, measured twist windup, implausible replies,
overrun streak); encode all frames (p_des the guarded set-point, v_des by the gait's command
law — 0, or the set-point's own rate on ``rate_feedforward`` (``shared.command_law``) —, the
description's kp and kd: the law the studio certified the gait under); send.  The loop sleeps
to just before the deadline and spins the rest; a late cycle is counted, never made up by
bursting.

FAULT sends damping commands (kp 0, the actuator's watchdog kd), then ``FD`` to every node, and
the run ends with the reason.  Every exception that leaves the loop (a bus error from
``bus.send`` as much as a fault check) takes that same safe stop and ends as
:class:`FaultError`.  Feedback is stale when a node has not answered the commands of
``stale_cycles`` cycles that were actually sent and that it had time to answer (``reply_grace``
of a period): a stall of the executor's own process sends nothing, and the late cycles right
after it drain before the nodes could answer, so a stall shows as overruns (``overrun`` events
with their lateness), not as silence.
With a steering block in the gait and an IMU in the description (and ``steer`` left on), the
cycle also reads the IMU's frames (``onboard.heading``: garbage rejected with an event, never fed
on), computes the virtual chassis heading from the measured joints and the IMU link's attitude,
and steers through ``onboard.steering.Steerer`` (the studio's replay runs the same path): the
reference is the gait's line, taken at arming from the first accepted sample, turned by
``heading_offset``.  No heading at arming, or none for the IMU's ``stale_cycles`` while
RUNNING: the gait runs on open-loop with an event, or, when the gait requires steering, the run
takes the safe stop.

Events reach ``on_event`` typed: ``(kind, line)`` with kind ``lifecycle``, ``guard``,
``overrun`` or ``steering``.  Units: rad, rad/s, s.
"""

from __future__ import annotations

import enum
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np
import numpy.typing as npt

from onboard.guards import (
    Envelope,
    feedback_freshness,
    reply_plausible,
    setpoint_guards,
    tracking_error,
    twist_windup,
)
from onboard.heading import ChassisHeading, ImuReceiver, PoseReceiver, Quaternion
from onboard.schedule import DONE, RAMP_OUT, RUNNING, PhaseStepper, RampWindows, schedule_target
from onboard.steering import Steerer
from shared.command_law import velocity_setpoints
from shared.errors import SnakegaitError
from shared.gaiteval import GaitClock, coefficients
from shared.gaitfile import GaitFile
from shared.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    CommandEncoder,
    MitRanges,
    decode_replies,
    still_torque,
)
from shared.robot import RobotDescription
from shared.steering import TaperShape

FloatArray = npt.NDArray[np.float64]


class State(enum.Enum):
    IDLE = "IDLE"
    ARMED = "ARMED"
    RAMP_IN = "RAMP_IN"
    RUNNING = "RUNNING"
    RAMP_OUT = "RAMP_OUT"
    FAULT = "FAULT"


class FaultError(SnakegaitError, RuntimeError):
    """The run ended in FAULT; the message is the reason."""


class ExecutorConfigError(SnakegaitError, ValueError):
    """An executor setting out of range (the message names it)."""


@dataclass(frozen=True)
class ExecutorConfig:
    # Hz the loop runs at.  None: the robot description's ``[control] command_rate_hz``, the
    # rate its gaits were certified at; any other rate is refused (ExecutorConfigError), since
    # the certificate's replay, rate limit per cycle and tracking-fault cycles hold at that one.
    rate_hz: float | None = None
    arm_timeout: float = 1.0  # s to hear every node after FC
    stale_cycles: int = 5  # a node silent this many cycles is a fault
    # Share of the period after a send before its replies are owed: a late loop that drains
    # right after sending (an overrun restarts the schedule at once) has given the nodes no
    # time, and that cycle's silence is not counted (see feedback_freshness).
    reply_grace: float = 0.5
    overrun_streak: int = 5  # consecutive late cycles that fault
    # s spent spinning before each deadline instead of sleeping, at most spin_share of the
    # period: a sleeping thread wakes late by the kernel's wake-up latency (on this project's
    # VMs, up to ~1 ms), a spinning one on time, at the price of that share of a core.
    spin: float = 0.001
    spin_share: float = 0.2
    reply_tolerance: float = 0.2  # rad beyond the hard stops a reply may claim before it's insane
    gc_slack: float = 0.004  # s left before a deadline that is worth a young-generation collect
    start_history: int = 8192  # cycle start times kept for the loop statistics (a ring)
    # Steer a gait that has a steering block (False: run its formula open-loop, as --no-steer).
    steer: bool = True
    # rad: the direction to hold, counter-clockwise from the gait's line as it is at arming.
    heading_offset: float = 0.0
    # Commanded heading changes: (s since the ramp-in began, rad counter-clockwise), in order.
    turns: tuple[tuple[float, float], ...] = ()
    # Waypoints to steer through, m: x along the line held at arming, y to its left, from
    # where the robot is at the first position (``onboard.steering.Steerer.follow_waypoints``).
    waypoints: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ExecutorConfigError(f"rate must be a positive number of Hz, got {self.rate_hz}")
        if not (math.isfinite(self.spin) and self.spin >= 0):
            raise ExecutorConfigError(f"spin must be ≥ 0 s, got {self.spin}")
        if not 0.0 <= self.spin_share <= 1.0:
            raise ExecutorConfigError(f"spin_share must be within [0, 1], got {self.spin_share}")
        if not 0.0 <= self.reply_grace < self.stale_cycles:
            raise ExecutorConfigError(
                f"reply_grace must be within [0, stale_cycles) periods, got {self.reply_grace}"
            )
        if self.start_history < 2:
            raise ExecutorConfigError(f"start_history must be ≥ 2, got {self.start_history}")
        if not math.isfinite(self.heading_offset):
            raise ExecutorConfigError(f"heading_offset must be finite, got {self.heading_offset}")
        for at, change in self.turns:
            if not (math.isfinite(at) and at >= 0 and math.isfinite(change)):
                raise ExecutorConfigError(
                    f"a turn needs a time ≥ 0 s and a finite angle: {at}, {change}"
                )
        for x, y in self.waypoints:
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ExecutorConfigError(f"a waypoint needs finite x, y in m: {x}, {y}")
        if self.waypoints and self.turns:
            raise ExecutorConfigError(
                "waypoints and commanded turns together: a route sets its own headings"
            )

    def period_spin(self, rate_hz: float) -> float:
        """s actually spun before each deadline at ``rate_hz``: ``spin``, at most ``spin_share``
        of the period."""
        return min(self.spin, self.spin_share / rate_hz)


def sleep_then_spin(deadline: float, spin: float, clock: Callable[[], float]) -> None:
    """Sleep until ``spin`` s before ``deadline`` (on ``clock``), then busy-wait the rest."""
    remaining = deadline - clock()
    if remaining > spin:
        time.sleep(remaining - spin)
    while clock() < deadline:
        pass


@dataclass
class Stats:
    cycles: int = 0
    overruns: int = 0
    clamps: int = 0
    wrong_id_replies: int = 0
    imu_accepted: int = 0
    imu_rejected: int = 0
    worst_lateness: float = 0.0  # s


@dataclass
class Executor:
    robot: RobotDescription
    gait: GaitFile
    bus: can.BusABC
    config: ExecutorConfig = field(default_factory=ExecutorConfig)
    clock: Callable[[], float] = time.monotonic
    # Lock-step hook: when set, waiting for a deadline is handed to it (a simulator advancing
    # its own time, with ``clock`` reading that time) instead of sleeping.  Tests only.
    wait: Callable[[float], None] | None = None
    on_event: Callable[[str, str], None] = lambda kind, line: None  # (kind, line), see above
    # Every frame sent (received=False) and every reply read (True): (time, id, data, received).
    frame_sink: Callable[[float, int, bytes, bool], None] | None = None
    on_cycle: Callable[[Executor], None] | None = None  # after each cycle's frames are sent
    state: State = State.IDLE
    stats: Stats = field(default_factory=Stats)

    def __post_init__(self) -> None:
        n = self.robot.n_joints
        self.coefficients = coefficients(self.gait)
        self.rate_hz = self.robot.control.command_rate_hz
        if self.config.rate_hz is not None and self.config.rate_hz != self.rate_hz:
            raise ExecutorConfigError(
                f"rate {self.config.rate_hz:g} Hz: robot {self.robot.name}'s gaits are certified "
                f"at {self.rate_hz:g} Hz ([control] command_rate_hz), and run at no other rate"
            )
        self.dt = 1.0 / self.rate_hz
        self._spin = self.config.period_spin(self.rate_hz)
        self.gait_clock = GaitClock(self.coefficients, self.dt)
        self.ranges = MitRanges.for_robot(self.robot)
        self.encoder = CommandEncoder(self.ranges, n)
        self.envelope = Envelope.for_robot(self.robot)
        self.max_rate = self.robot.velocity_limits()
        self.ramp_windows = RampWindows.for_kinds([j.kind for j in self.robot.joints])
        self.kp = np.full(n, self.robot.control.kp)
        self.kd = np.full(n, self.robot.control.kd)
        self._feedforward = self.gait.command_law == "rate_feedforward"
        # With v_des = 0 (the position law, the safe stop's damping), t_ff cancels what the
        # velocity field's zero adds through kd (``shared.mit.still_torque``): the frame then
        # pushes no joint by more than 0.05 N·m, as the certified replay assumes.
        self._still = still_torque(self.ranges, self.kd)
        self.damping_kd = np.array(
            [self.robot.actuator_of(i).watchdog_kd for i in range(n)], dtype=np.float64
        )
        self._still_damping = still_torque(self.ranges, self.damping_kd)
        self.index_of = {can_id: i for i, can_id in enumerate(self.robot.can_ids())}
        self.measured = np.zeros(n)
        self.silent_cycles = np.zeros(n, dtype=np.int64)
        self.tracking_cycles = np.zeros(n, dtype=np.int64)
        self.command = np.zeros(n)
        lower, upper = self.robot.position_limits()
        self.sane_lower = lower - self.config.reply_tolerance
        self.sane_upper = upper + self.config.reply_tolerance
        self.twist_limit = self.robot.twist_limits()
        # The tracking fault's limits are the robot description's (its hash covers them), so
        # the executor faults on exactly what certification proved a gait stays clear of.
        self.tracking_limit = self.robot.safety.tracking_error_limit
        self.tracking_fault_cycles = self.robot.safety.tracking_error_cycles
        self._reply_rows = np.zeros((n, 6), dtype=np.uint8)
        # The pose the ramp-in starts from: the measured pose clipped into the envelope, set on
        # arming (before it, the zero pose: ``compute`` is defined from construction on).
        self._ramp_start = np.zeros(n)
        self._sent_at = -math.inf  # clock s of the last cycle's commands
        self.fault_reason: str | None = None
        self._late_streak = 0
        self.cycle_starts = np.zeros(self.config.start_history)  # monotonic s, a ring
        self._messages = [
            can.Message(arbitration_id=can_id, data=bytes(8), is_extended_id=False)
            for can_id in self.robot.can_ids()
        ]
        self._setup_steering()

    # --- steering ----------------------------------------------------------------------------

    def _setup_steering(self) -> None:
        """The steering path, when the gait has a block, the robot an IMU and ``steer`` is on."""
        block, imu = self.gait.steering, self.robot.imu
        self.u, self.u_dot = 0.0, 0.0
        self._turns_done = 0
        self.steerer: Steerer | None = None
        self.imu_receiver: ImuReceiver | None = None
        self.pose_receiver: PoseReceiver | None = None
        if block is None:
            return
        if block.required and not self.config.steer:
            raise ExecutorConfigError(
                f"gait {self.gait.gait_id} requires steering: it does not run open-loop"
            )
        if imu is None:
            if block.required:
                raise ExecutorConfigError(
                    f"gait {self.gait.gait_id} requires steering; {self.robot.name} has no IMU"
                )
            return
        if not self.config.steer:
            return
        self.imu_receiver = ImuReceiver(imu)
        self.pose_receiver = None if self.robot.pose is None else PoseReceiver(self.robot.pose)
        self._pose_rejecting = False
        self.chassis = ChassisHeading(self.robot)
        self.taper = TaperShape.of(block)
        self.steerer = Steerer(
            block,
            self.dt,
            imu.stale_cycles,
            on_event=lambda text: self._event("steering", text),
        )
        self._rejecting = False
        self._attitude: Quaternion | None = None

    def _feed_imu(self, arbitration_id: int, data: bytes) -> None:
        receiver = self.imu_receiver
        if receiver is None:
            return
        reason = receiver.feed(arbitration_id, data)
        if reason is not None:
            self.stats.imu_rejected += 1
            if not self._rejecting:  # one event per streak of rejected samples
                self._event("steering", f"IMU sample rejected: {reason}")
            self._rejecting = True
        elif receiver.last_reason is None and self._rejecting and receiver.accepted:
            self._rejecting = False
            self._event("steering", "IMU samples accepted again")

    def _feed_pose(self, data: bytes) -> None:
        receiver = self.pose_receiver
        if receiver is None:
            return
        reason = receiver.feed(data, self.clock())
        if reason is not None and not self._pose_rejecting:
            self._event("steering", f"position fix rejected: {reason}")
        elif reason is None and self._pose_rejecting:
            self._event("steering", "position fixes accepted again")
        self._pose_rejecting = reason is not None

    def _position(self) -> tuple[float, float] | None:
        receiver = self.pose_receiver
        return None if receiver is None else receiver.newest(self.clock(), self.dt)

    def _newest_sample(self) -> bool:
        """Take the IMU sample accepted since the last cycle, if any; True when there was."""
        if self.imu_receiver is None:
            return False
        attitude = self.imu_receiver.take()
        if attitude is None:
            return False
        self.stats.imu_accepted += 1
        self._attitude = attitude
        return True

    def _heading(self) -> float | None:
        """The chassis heading from the measured joints and the newest accepted attitude."""
        if self._attitude is None:
            return None
        try:
            return self.chassis(self.measured, self._attitude)
        except ValueError:  # the chassis stands on end: no heading this cycle
            return None

    def _take_reference(self) -> None:
        """Arming: the gait's line from the heading at rest, or no steering (with an event)."""
        steerer = self.steerer
        if steerer is None:
            return
        self._newest_sample()
        heading = self._heading()
        if heading is None:
            if steerer.steering.required:
                raise FaultError("arming: no IMU sample, and the gait requires steering")
            self._event("steering", "no IMU sample at arming: the gait runs open-loop")
            self.steerer = None
            return
        steerer.hold_line(heading, self.config.heading_offset)
        self._event(
            "steering",
            f"holding the gait's line: reference {math.degrees(steerer.reference or 0.0):+.1f}° "
            f"(chassis {math.degrees(heading):+.1f}° at arming)",
        )
        if self.config.waypoints:
            steerer.follow_waypoints(self.config.waypoints)
            self._event("steering", f"{len(self.config.waypoints)} waypoints to steer through")

    def _steer(
        self, phi: FloatArray, phi_dot: FloatArray, phase: State, elapsed: float
    ) -> tuple[FloatArray, FloatArray]:
        steerer = self.steerer
        if steerer is None:
            return phi, phi_dot
        turns = self.config.turns
        if self._turns_done < len(turns) and elapsed >= turns[self._turns_done][0]:
            change = turns[self._turns_done][1]
            if steerer.reference is not None:
                steerer.turn(change)
                self._event("steering", f"turn {math.degrees(change):+.1f}° commanded")
            self._turns_done += 1
        fresh = self._newest_sample()
        self.u, self.u_dot = steerer.update(phase.value, fresh, self._heading, self._position)
        if steerer.let_go and steerer.steering.required:
            raise FaultError(
                f"no accepted IMU sample for {steerer.missing} cycles, and the gait requires "
                "steering"
            )
        return self.taper.targets(phi, phi_dot, self.coefficients.offset, self.u, self.u_dot)

    # --- bus ---------------------------------------------------------------------------------

    def _event(self, kind: str, text: str) -> None:
        self.on_event(kind, f"{self.clock():.6f} {self.state.value}: {text}")

    def _transition(self, state: State, why: str) -> None:
        self._event("lifecycle", f"-> {state.value} ({why})")
        self.state = state

    def _send_all(self, frames: npt.NDArray[np.uint8] | list[bytes]) -> None:
        sink = self.frame_sink
        for message, frame in zip(self._messages, frames, strict=True):
            message.data = bytearray(frame)
            self.bus.send(message)
            if sink is not None:
                sink(time.time(), message.arbitration_id, bytes(message.data), False)

    def _send_special(self, data: bytes) -> None:
        self._send_all([data] * self.robot.n_joints)

    def _drain(self, first_timeout: float = 0.0) -> npt.NDArray[np.bool_]:
        """Read every waiting reply (waiting up to ``first_timeout`` s for the first); returns
        which nodes were heard from.  The one reply path, arming's and running's alike: every
        frame reaches the sink, a reply from an unknown ID is counted, and an implausible
        position (beyond the stops by more than ``reply_tolerance``) is a FaultError.

        Each node's latest reply lands in its row of a preallocated buffer, and the buffer is
        decoded in one call, row by row with that joint's own actuator ranges.
        """
        heard = np.zeros(self.robot.n_joints, dtype=bool)
        sink, host, rows = self.frame_sink, self.robot.host_can_id, self._reply_rows
        timeout = first_timeout
        while (message := self.bus.recv(timeout=timeout)) is not None:
            timeout = 0.0
            if sink is not None:
                sink(message.timestamp, message.arbitration_id, bytes(message.data), True)
            if message.arbitration_id != host or len(message.data) != 6:
                if self.imu_receiver is not None and self.imu_receiver.owns(message.arbitration_id):
                    self._feed_imu(message.arbitration_id, bytes(message.data))
                elif self.pose_receiver is not None and self.pose_receiver.owns(
                    message.arbitration_id
                ):
                    self._feed_pose(bytes(message.data))
                continue
            index = self.index_of.get(message.data[0])
            if index is None:
                self.stats.wrong_id_replies += 1
                continue
            rows[index] = np.frombuffer(bytes(message.data), dtype=np.uint8)
            heard[index] = True
        if heard.any():
            reply = decode_replies(rows, self.ranges)
            implausible = heard & ~reply_plausible(reply.p, self.sane_lower, self.sane_upper)
            if implausible.any():
                index = int(np.flatnonzero(implausible)[0])
                raise FaultError(
                    f"{self.robot.joints[index].name} reports {reply.p[index]:+.3f} rad, "
                    "beyond its stops"
                )
            self.measured = np.where(heard, reply.p, self.measured)
        return heard

    # --- lifecycle ---------------------------------------------------------------------------

    def arm(self) -> None:
        """Zero-gain commands, then FC to each node; wait until every node has answered.

        On a fault (a node silent for ``arm_timeout``, an implausible reply, a bus error) it
        takes the safe stop itself, as :meth:`run` does, and raises FaultError.  The guards
        start from the measured pose clipped into the certified envelope, so the first
        set-point is inside it even when a joint rests past a margin (a reply may lie up to
        ``reply_tolerance`` beyond the stops and still be plausible)."""
        if self.state != State.IDLE:
            raise RuntimeError(f"arm from {self.state.value}, not IDLE")
        try:
            self._arm()
        except FaultError as exc:
            self.fault(str(exc))
            raise
        except Exception as exc:
            reason = f"arming: {_describe(exc)}"
            self.fault(reason)
            raise FaultError(reason) from exc

    def _arm(self) -> None:
        self._send_all(self.encoder.encode(0.0, 0.0, 0.0, 0.0, 0.0))
        self._send_special(ENTER_MOTOR_MODE)
        heard = np.zeros(self.robot.n_joints, dtype=bool)
        deadline = self.clock() + self.config.arm_timeout
        while not heard.all() or self._imu_owed():
            if self.clock() > deadline:
                if heard.all():
                    break  # every node answered; the IMU did not (_take_reference says so)
                silent = [self.robot.joints[i].name for i in np.flatnonzero(~heard)]
                raise FaultError(f"arming: no reply from {', '.join(silent)}")
            if self.wait is not None:
                self.wait(self.clock() + 0.001)
            heard |= self._drain(first_timeout=0.0 if self.wait is not None else 0.01)
        inside = np.clip(self.measured, self.envelope.lower, self.envelope.upper)
        outside = np.flatnonzero(inside != self.measured)
        if outside.size:
            index = int(outside[0])
            self._event(
                "guard",
                f"{self.robot.joints[index].name} measured {self.measured[index]:+.3f} rad, "
                f"outside the envelope: the ramp-in starts from {inside[index]:+.3f} rad"
                + (f" ({outside.size} joints)" if outside.size > 1 else ""),
            )
        self.command = inside
        self._ramp_start = np.array(inside)
        self._take_reference()
        self._transition(State.ARMED, "every node answered")

    def _imu_owed(self) -> bool:
        """Arming waits for an accepted IMU sample too, when the run steers."""
        receiver = self.imu_receiver
        return self.steerer is not None and receiver is not None and receiver.accepted == 0

    def _target(self, t_ramp: float, t_gait: float, phase: State) -> tuple[FloatArray, FloatArray]:
        phi, phi_dot = self._steer(*self.gait_clock(t_gait), phase, t_gait)
        return schedule_target(
            phase.value,
            phi,
            phi_dot,
            self._ramp_start,
            t_ramp,
            self.gait.ramp_in,
            self.gait.ramp_out,
            self.ramp_windows,
        )

    def _checks(self, heard: npt.NDArray[np.bool_]) -> None:
        names = self.robot.joint_names
        owed = self.clock() - self._sent_at >= self.config.reply_grace * self.dt
        self.silent_cycles, stale = feedback_freshness(
            self.silent_cycles, heard, self.config.stale_cycles, owed
        )
        if stale.any():
            silent = ", ".join(names[i] for i in np.flatnonzero(stale))
            raise FaultError(f"stale feedback from {silent}")
        wound = twist_windup(self.measured, self.twist_limit)
        if wound.any():
            index = int(np.flatnonzero(wound)[0])
            raise FaultError(
                f"{names[index]} measured {self.measured[index]:+.3f} rad: "
                "twist windup past the margin"
            )
        self.tracking_cycles, lost = tracking_error(
            self.measured,
            self.command,
            self.tracking_limit,
            self.tracking_cycles,
            self.tracking_fault_cycles,
        )
        if lost.any():
            index = int(np.flatnonzero(lost)[0])
            error = abs(self.measured[index] - self.command[index])
            raise FaultError(
                f"{names[index]} tracking error {error:.3f} rad for "
                f"{self.tracking_fault_cycles} cycles"
            )

    def compute(self, t_ramp: float, t_gait: float, phase: State) -> npt.NDArray[np.uint8]:
        """One cycle's compute, no I/O: evaluate the gait (blended for a ramp), the set-point
        guards (clamps counted and logged), encode.  Returns the ``(joint, 8)`` frames, a view
        of the encoder's buffer valid until the next call."""
        target, _ = self._target(t_ramp, t_gait, phase)
        previous = self.command
        self.command, inside, limited = setpoint_guards(
            previous, target, self.envelope, self.max_rate, self.dt
        )
        clamped = int(np.count_nonzero(inside.clamped)) + int(np.count_nonzero(limited.clamped))
        if clamped:
            self.stats.clamps += clamped
            for line in inside.events(self.robot.joint_names, target):
                self._event("guard", line)
        # v_des by the law the gait was certified under (``shared.command_law``): 0 on the
        # position law, τ = kp (p − q) − kd q̇; the guarded set-point's own rate on the rate
        # feed-forward.  Never a law the certificate did not replay: sending the gait's rate
        # under a position-law certificate moved the searched SEELS gait 0.91 m further off
        # its line than its certificate says (docs/onboard.md, "The command law").
        if self._feedforward:
            velocity = velocity_setpoints(
                "rate_feedforward", previous, self.command[None], self.dt
            )[0]
            return self.encoder.encode(self.command, velocity, self.kp, self.kd, 0.0)
        return self.encoder.encode(self.command, 0.0, self.kp, self.kd, self._still)

    def _cycle(self, t_ramp: float, t_gait: float, phase: State) -> None:
        heard = self._drain()
        if phase != State.ARMED:
            self._checks(heard)
        self._send_all(self.compute(t_ramp, t_gait, phase))
        self._sent_at = self.clock()

    def run(
        self,
        duration: float | None = None,
        stop: Callable[[], bool] = lambda: False,
        abort: Callable[[], str | None] = lambda: None,
    ) -> None:
        """RAMP_IN, RUNNING (for ``duration`` s, or until the gait's end, the end of its certified
        span or ``stop()``), RAMP_OUT, then zero gains and FD.  ``abort()`` returning a reason,
        checked every cycle, is an immediate safe stop.  Raises FaultError after the safe stop of
        a FAULT."""
        if self.state != State.ARMED:
            raise RuntimeError(f"run from {self.state.value}, not ARMED")
        gait_end = self.gait.duration if isinstance(self.gait.duration, float) else None
        # No longer than the certificate's replay covered (a periodic gait ends there).
        certified = self.gait.certified_span
        run_for = min(d for d in (duration, gait_end, certified, float("inf")) if d is not None)
        schedule = PhaseStepper(self.gait.ramp_in, run_for, self.gait.ramp_out)
        state = State.RAMP_IN
        self._transition(State.RAMP_IN, f"{self.gait.ramp_in:.2f} s onto the gait")
        start = self.clock()
        # Cycle k of the current schedule is due at start + origin + k·dt, and the gait is
        # evaluated at that instant, not at the jittery wake-up: the set-points are a uniform
        # sampling of the certified formula.  An overrun restarts the schedule from now.
        origin, k = 0.0, 0
        self._late_streak = 0
        # No collector pauses inside a cycle: freeze what exists, collect only in slack time.
        gc.freeze()
        gc.disable()
        try:
            while True:
                if (reason := abort()) is not None:
                    raise FaultError(reason)
                started = self.clock()
                elapsed = origin + k * self.dt
                asked = state == State.RUNNING and stop()
                if schedule.step(elapsed, asked):
                    if schedule.phase == DONE:
                        break
                    state = State(schedule.phase)  # only on a transition, not every cycle
                    why = {RUNNING: "ramp-in complete", RAMP_OUT: "done"}[schedule.phase]
                    self._transition(state, "stop requested" if asked else why)
                self.cycle_starts[self.stats.cycles % self.config.start_history] = started
                self._cycle(schedule.t_ramp(elapsed), elapsed, state)
                self.stats.cycles += 1
                if self.on_cycle is not None:
                    self.on_cycle(self)
                k += 1
                if not self._pace(start + origin + k * self.dt):
                    origin, k = self.clock() - start, 0
        except FaultError as exc:
            self.fault(str(exc))
            raise
        except Exception as exc:  # a bus error, or any bug: the same safe stop, then say why
            reason = _describe(exc)
            self.fault(reason)
            raise FaultError(reason) from exc
        finally:
            gc.enable()
            gc.unfreeze()
        self._safe_stop()
        self._transition(State.IDLE, "ramp-out complete, motors off")

    def period_errors(self, cycles: int | None = None) -> FloatArray:
        """Cycle start to cycle start, minus the period (s), over the last ``cycles`` cycles
        (default: all that the start history holds).  An overrun shows as a large error."""
        held = min(self.stats.cycles, self.config.start_history)
        count = held if cycles is None else min(cycles, held)
        end = self.stats.cycles % self.config.start_history
        index = (end - count + np.arange(count)) % self.config.start_history
        errors: FloatArray = np.diff(self.cycle_starts[index]) - self.dt
        return errors

    def _pace(self, deadline: float) -> bool:
        """Wait for ``deadline`` and return True; past it, count an overrun and return False:
        the caller restarts its schedule from now (never caught up by bursting)."""
        lateness = self.clock() - deadline
        if lateness <= 0:
            self._late_streak = 0
            self._wait_until(deadline)
            return True
        self.stats.overruns += 1
        self.stats.worst_lateness = max(self.stats.worst_lateness, lateness)
        self._late_streak += 1
        self._event("overrun", f"overrun: {lateness * 1000:.2f} ms late, schedule restarted")
        if self._late_streak >= self.config.overrun_streak:
            raise FaultError(f"{self._late_streak} cycles in a row overran")
        return False

    def _wait_until(self, deadline: float) -> None:
        if self.wait is not None:
            self.wait(deadline)
            return
        if deadline - self.clock() > self.config.gc_slack:
            gc.collect(0)  # the youngest generation only: well under a millisecond
        sleep_then_spin(deadline, self._spin, self.clock)

    def _safe_stop(self) -> None:
        """Zero gains with damping (kp 0, the actuators' watchdog kd), then FD to every node.

        Best effort, frame by frame: a frame the bus refuses does not keep the others from
        being sent (a node that misses its frames damps on its own watchdog)."""
        frames = [
            *self.encoder.encode(self.measured, 0.0, 0.0, self.damping_kd, self._still_damping)
        ]
        failed: list[str] = []
        for batch in (frames, [EXIT_MOTOR_MODE] * self.robot.n_joints):
            for joint, (message, frame) in enumerate(zip(self._messages, batch, strict=True)):
                try:
                    self._send_one(message, frame)
                except Exception as exc:
                    failed.append(f"{self.robot.joints[joint].name}: {_describe(exc)}")
        if failed:
            self._event(
                "lifecycle",
                f"safe stop: {len(failed)} frames not sent (the nodes' watchdogs damp): "
                f"{failed[0]}",
            )

    def _send_one(self, message: can.Message, frame: npt.NDArray[np.uint8] | bytes) -> None:
        message.data = bytearray(frame)
        self.bus.send(message)
        if self.frame_sink is not None:
            self.frame_sink(time.time(), message.arbitration_id, bytes(message.data), False)

    def fault(self, reason: str) -> None:
        """Go to FAULT now: damping commands, then FD to every node."""
        self.fault_reason = reason
        self._transition(State.FAULT, reason)
        self._safe_stop()


def _describe(exc: BaseException) -> str:
    """``Type: message`` of an unexpected exception, for the fault record."""
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
