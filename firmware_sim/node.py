"""One simulated MIT-protocol actuator: the firmware's state machine, no I/O.

Behaviour modelled on the mini-cheetah / T-Motor firmware:

* It answers only frames addressed to its own CAN ID; replies go to the host ID, 6 bytes
  ``[id, p, v, i]`` with ``i = τ / torque_constant``.
* ``REST``: ordinary commands are ignored, but every frame addressed to the node is answered with
  its state.  ``FC`` enters ``MOTOR`` mode, ``FD`` exits to ``REST`` (zero torque), ``FE`` sets
  the current position as zero and the node stays silent for :data:`ZERO_SILENCE_S`.
* ``MOTOR``: each command sets p_des, v_des, kp, kd, t_ff; the torque
  ``τ = kp (p_des − p) + kd (v_des − v) + t_ff`` saturated to the torque limit is applied until the
  next command.  The reply is packed from the state *before* the new command takes effect.
* Watchdog: without a command for ``timeout_ms`` the node drops to ``DAMPING`` (kp 0, the model's
  watchdog kd, no feed-forward) and says so in its event log; the next command resumes motor mode.
* Entering motor mode starts from zero gains and no feed-forward: a stale command from before is
  never replayed (the "initial kick" of these motors).

Malformed frames (wrong length, ``FF×7`` followed by an unknown byte) are ignored and counted.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from shared.mit import (
    COMMAND_BYTES,
    ActuatorCodec,
    special_kind,
)
from shared.robot import ActuatorModel

ZERO_SILENCE_S = 1.0  # the real firmware is silent for about a second after FE


class Mode(enum.Enum):
    REST = "rest"
    MOTOR = "motor"
    DAMPING = "damping"  # the CAN watchdog tripped


@dataclass
class NodeCounters:
    commands: int = 0
    ignored_in_rest: int = 0
    replies: int = 0
    malformed: int = 0
    silent_drops: int = 0
    watchdog_trips: int = 0


@dataclass
class ActuatorNode:
    """The firmware of one joint's actuator.  Time ``now`` is simulation seconds."""

    can_id: int
    model: ActuatorModel
    torque_limit: float  # N·m
    mode: Mode = Mode.REST
    p_des: float = 0.0
    v_des: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    t_ff: float = 0.0
    zero_offset: float = 0.0  # rad: joint angle that reads as 0
    last_command_at: float = 0.0
    silent_until: float = -1.0
    torque: float = 0.0  # N·m, the last torque computed
    counters: NodeCounters = field(default_factory=NodeCounters)
    events: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.codec = ActuatorCodec.for_model(self.model)
        self.timeout_s = self.model.timeout_ms / 1000.0

    # --- frames ------------------------------------------------------------------------------

    def handle(self, data: bytes, now: float, position: float, velocity: float) -> bytes | None:
        """Process a frame addressed to this node; return the reply bytes, or None if silent.

        ``position`` and ``velocity`` are the joint's true state (rad, rad/s).
        """
        if len(data) != COMMAND_BYTES:
            self.counters.malformed += 1
            return None
        kind = special_kind(data)
        if kind is None and data[:7] == b"\xff" * 7:
            self.counters.malformed += 1  # FF×7 then an unknown byte: not a command either
            return None
        reply = self._reply(now, position, velocity)  # state before the frame takes effect
        if kind == "enter":
            self._enter_motor_mode(now, position)
        elif kind == "exit":
            self._set_mode(Mode.REST, now, "exit motor mode")
            self.torque = 0.0
        elif kind == "zero":
            self.zero_offset = position
            self.silent_until = now + ZERO_SILENCE_S
            self.events.append(f"{now:.3f} zero set at {position:+.4f} rad")
            return None
        else:
            self._command(data, now)
        if now < self.silent_until:
            self.counters.silent_drops += 1
            return None
        self.counters.replies += 1
        return reply

    def _reply(self, now: float, position: float, velocity: float) -> bytes:
        current = self.torque / self.model.torque_constant
        return self.codec.encode_reply(self.can_id, position - self.zero_offset, velocity, current)

    def _enter_motor_mode(self, now: float, position: float) -> None:
        # No stale set-point survives a mode change: hold where it is, with no gains.
        self.p_des, self.v_des = position - self.zero_offset, 0.0
        self.kp = self.kd = self.t_ff = 0.0
        self.last_command_at = now
        self._set_mode(Mode.MOTOR, now, "enter motor mode")

    def _command(self, data: bytes, now: float) -> None:
        if self.mode == Mode.REST:
            self.counters.ignored_in_rest += 1
            return
        values = self.codec.decode_command(data)
        if not all(map(math.isfinite, values)):
            self.counters.malformed += 1
            return
        self.p_des, self.v_des, self.kp, self.kd, self.t_ff = values
        self.counters.commands += 1
        self.last_command_at = now
        if self.mode == Mode.DAMPING:
            self._set_mode(Mode.MOTOR, now, "command resumed motor mode")

    def _set_mode(self, mode: Mode, now: float, why: str) -> None:
        if mode != self.mode:
            self.events.append(f"{now:.3f} {self.mode.value} -> {mode.value}: {why}")
        self.mode = mode

    # --- the control law -----------------------------------------------------------------------

    def servo_law(self, now: float) -> tuple[float, float, float]:
        """The law the firmware runs now, after the watchdog check, as (constant N·m,
        stiffness N·m/rad, damping N·m·s/rad): ``τ = constant − stiffness·q − damping·q̇``
        before saturation, q and q̇ the joint's sensed angle and rate (the zero offset folded
        into the constant).  The firmware runs it far faster than the physics steps, so the
        plant integrates it as a law of the state (``firmware_sim.torque``)."""
        if self.mode == Mode.MOTOR and now - self.last_command_at > self.timeout_s:
            self.counters.watchdog_trips += 1
            self._set_mode(Mode.DAMPING, now, f"no command for {self.model.timeout_ms:.0f} ms")
        if self.mode == Mode.REST:
            return 0.0, 0.0, 0.0
        if self.mode == Mode.DAMPING:
            return 0.0, 0.0, self.model.watchdog_kd
        constant = self.kp * (self.p_des + self.zero_offset) + self.kd * self.v_des + self.t_ff
        return constant, self.kp, self.kd

    def law(self, now: float, position: float, velocity: float) -> tuple[float, float, float]:
        """:meth:`servo_law` now, and the torque it gives at the sensed state (``position``,
        ``velocity``), saturated to the torque limit, kept as :attr:`torque` (what the replies
        report as current)."""
        constant, stiffness, damping = self.servo_law(now)
        torque = constant - stiffness * position - damping * velocity
        self.torque = max(-self.torque_limit, min(self.torque_limit, torque))
        return constant, stiffness, damping

    def compute_torque(self, now: float, position: float, velocity: float) -> float:
        """The torque the firmware applies now (N·m) at the sensed state (:meth:`law`)."""
        self.law(now, position, velocity)
        return self.torque
