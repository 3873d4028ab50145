"""A bus monitor: decodes every frame with the shared codec and referees what the host sent.

:class:`BusMonitor` is a python-can ``Listener`` (attach it with ``can.Notifier`` or feed it
messages); it records every command, special frame and reply, and flags any command that
leaves the robot's limits: a set-point outside the joint's hard stops, a velocity feed-forward
above its set-point rate limit, a feed-forward torque above its torque limit.  Tests use it as
the independent judge of what the onboard executor put on the bus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import can

from shared.mit import (
    COMMAND_BYTES,
    REPLY_BYTES,
    ActuatorCodec,
    MitRanges,
    special_kind,
)
from shared.robot import RobotDescription

FrameKind = Literal["command", "enter", "exit", "zero", "reply", "malformed", "other"]


@dataclass(frozen=True)
class Record:
    timestamp: float  # s, the message's timestamp
    arbitration_id: int
    kind: FrameKind
    joint: str | None
    fields: dict[str, float]


@dataclass
class BusMonitor(can.Listener):
    robot: RobotDescription
    records: list[Record] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._joint_by_id = {j.can_id: i for i, j in enumerate(self.robot.joints)}
        models = [self.robot.actuator_of(i) for i in range(self.robot.n_joints)]
        self._codecs = [ActuatorCodec.for_model(m) for m in models]
        self._v_lsb = [float(MitRanges.from_model(m).lsb("v")) for m in models]

    def on_message_received(self, msg: can.Message) -> None:
        data = bytes(msg.data)
        if msg.arbitration_id == self.robot.host_can_id and len(data) == REPLY_BYTES:
            self._reply(msg, data)
            return
        index = self._joint_by_id.get(msg.arbitration_id)
        if index is None or msg.is_extended_id:
            self._record(msg, "other", None, {})
            return
        joint = self.robot.joints[index]
        if len(data) != COMMAND_BYTES:
            self._record(msg, "malformed", joint.name, {})
            return
        kind = special_kind(data)
        if kind is not None:
            self._record(msg, kind, joint.name, {})
            return
        command = self._codecs[index].decode_command(data)
        values = dict(zip(("p", "v", "kp", "kd", "t"), command, strict=True))
        self._record(msg, "command", joint.name, values)
        lower, upper = joint.position_limit
        problems = []
        if not lower <= values["p"] <= upper:
            problems.append(f"p_des {values['p']:+.4f} outside [{lower:+.4f}, {upper:+.4f}] rad")
        if abs(values["v"]) > joint.velocity_limit + self._v_lsb[index]:
            problems.append(f"v_des {values['v']:+.3f} beyond {joint.velocity_limit} rad/s")
        if abs(values["t"]) > joint.torque_limit:
            problems.append(f"t_ff {values['t']:+.2f} beyond {joint.torque_limit} N·m")
        for problem in problems:
            self.violations.append(f"{msg.timestamp:.4f} {joint.name}: {problem}")

    def _reply(self, msg: can.Message, data: bytes) -> None:
        index = self._joint_by_id.get(data[0])
        if index is None:
            self._record(msg, "malformed", None, {"actuator_id": float(data[0])})
            return
        _, p, v, i = self._codecs[index].decode_reply(data)
        values = {"p": p, "v": v, "i": i}
        self._record(msg, "reply", self.robot.joints[index].name, values)

    def _record(
        self, msg: can.Message, kind: FrameKind, joint: str | None, values: dict[str, float]
    ) -> None:
        self.records.append(Record(msg.timestamp, msg.arbitration_id, kind, joint, values))

    def count(self, kind: FrameKind, joint: str | None = None) -> int:
        return sum(
            1 for r in self.records if r.kind == kind and (joint is None or r.joint == joint)
        )
