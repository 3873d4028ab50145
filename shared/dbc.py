"""The DBC file that describes the MIT frames of a robot for standard CAN tools.

``shared/actuator.dbc`` is :func:`build_dbc` of the bundled robots (they share IDs and ranges; a
test keeps the file and the builder in step).  One command message per actuator CAN ID, one reply
message on the host ID.  Signals are Motorola (big-endian) with ``factor = span / (2^bits - 1)``
and ``offset = min``, so a DBC-reading tool decodes exactly what :mod:`shared.mit` encodes.  A tool
decodes a code to ``offset + code * factor``, which is the codec's ``uint_to_float``.

``python -m shared.dbc [ROBOT] > shared/actuator.dbc`` regenerates the file.
"""

from __future__ import annotations

import sys

from shared.robot import ActuatorModel, RobotDescription, load_robot

# (signal, field, DBC start bit of the MSB in Motorola "sawtooth" numbering, bits, unit)
COMMAND_SIGNALS = (
    ("P_des", "p", 7, 16, "rad"),
    ("V_des", "v", 23, 12, "rad/s"),
    ("Kp", "kp", 27, 12, "N.m/rad"),
    ("Kd", "kd", 47, 12, "N.m.s/rad"),
    ("T_ff", "t", 51, 12, "N.m"),
)
REPLY_SIGNALS = (
    ("P", "p", 15, 16, "rad"),
    ("V", "v", 31, 12, "rad/s"),
    ("I", "i", 35, 12, "A"),
)


def _signal(model: ActuatorModel, name: str, field: str, start: int, bits: int, unit: str) -> str:
    low = float(getattr(model, f"{field}_min"))
    high = float(getattr(model, f"{field}_max"))
    factor = (high - low) / (2**bits - 1)
    return (
        f' SG_ {name} : {start}|{bits}@0+ ({factor!r},{low!r}) [{low!r}|{high!r}] "{unit}" '
        "Vector__XXX"
    )


def build_dbc(robot: RobotDescription) -> str:
    """DBC text for every actuator of ``robot`` (all joints must share one actuator model)."""
    models = {robot.joints[i].actuator for i in range(robot.n_joints)}
    if len(models) != 1:
        raise ValueError(f"robot {robot.name}: one DBC reply message needs one actuator model")
    model = robot.actuator_of(0)
    lines = [
        'VERSION ""',
        "",
        "NS_ :",
        "",
        "BS_:",
        "",
        "BU_: Host Actuator",
        "",
    ]
    for joint in robot.joints:
        lines.append(f"BO_ {joint.can_id} MIT_Command_{joint.can_id:02d}: 8 Host")
        lines.extend(_signal(model, *signal) for signal in COMMAND_SIGNALS)
        lines.append("")
    lines.append(f"BO_ {robot.host_can_id} MIT_Reply: 6 Actuator")
    lines.append(' SG_ Actuator_ID : 7|8@0+ (1,0) [0|255] "" Host')
    lines.extend(_signal(model, *signal) for signal in REPLY_SIGNALS)
    lines.append("")
    lines.append(
        'CM_ BO_ 0 "Reply to the host: byte 0 names the actuator; demultiplex on Actuator_ID.";'
    )
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    robot = load_robot(sys.argv[1] if len(sys.argv) > 1 else "eels")
    sys.stdout.write(build_dbc(robot))


if __name__ == "__main__":
    main()
