"""The DBC file that describes the MIT frames of a robot for standard CAN tools.

``shared/actuator.dbc`` is :func:`build_dbc` of the bundled robots (they share IDs and ranges; a
test keeps the file and the builder in step).  One command message per actuator CAN ID, one reply
message on the host ID.  Signals are Motorola (big-endian) with ``factor = span / (2^bits - 1)``
and ``offset = min``, so a DBC-reading tool decodes exactly what :mod:`shared.mit` encodes.  A tool
decodes a code to ``offset + code * factor``, which is the codec's ``uint_to_float``.

``shared/sensors.dbc`` is :func:`build_sensor_dbc`: the IMU's two frames (``shared.imu``) and
the position source's (``shared.pose``), signed Motorola signals whose most negative code is the
not-available value (a ``VAL_`` entry names it; a DBC tool decodes the code itself, the codec
NaN).

``python -m shared.dbc [ROBOT] > shared/actuator.dbc`` and
``python -m shared.dbc --sensors [ROBOT] > shared/sensors.dbc`` regenerate the files.
"""

from __future__ import annotations

import sys

from shared import imu, pose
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


def _motorola_start(position: int) -> int:
    """DBC start bit (sawtooth numbering) of the field whose MSB is message bit ``position``
    (0 = the MSB of byte 0)."""
    return (position // 8) * 8 + 7 - position % 8


def build_sensor_dbc(robot: RobotDescription) -> str:
    """DBC text for the IMU frames of ``robot`` and its position source's (when it names one);
    raises ValueError when it names no IMU."""
    if robot.imu is None:
        raise ValueError(f"robot {robot.name} names no IMU")
    q_bits, q_na = imu.QUATERNION_BITS, imu.QUATERNION_NA
    q_factor = 1.0 / imu.QUATERNION_SCALE
    q_top = (2 ** (q_bits - 1) - 1) * q_factor
    lines = ['VERSION ""', "", "NS_ :", "", "BS_:", "", "BU_: Host Imu Localization", ""]
    lines.append(f"BO_ {robot.imu.can_id} IMU_Orientation: 8 Imu")
    for k, axis in enumerate("wxyz"):
        start = _motorola_start(k * q_bits)
        lines.append(
            f' SG_ Q_{axis} : {start}|{q_bits}@0- ({q_factor!r},0) [{-q_top!r}|{q_top!r}] "" Host'
        )
    seq_start = _motorola_start(4 * q_bits)
    lines.append(f' SG_ Seq : {seq_start}|{imu.SEQ_BITS_ORIENTATION}@0+ (1,0) [0|15] "" Host')
    lines.append("")
    r_bits, r_top = imu.RATE_BITS, (2 ** (imu.RATE_BITS - 1) - 1) * imu.RATE_LSB
    lines.append(f"BO_ {robot.imu.can_id + 1} IMU_Rate: 8 Imu")
    for k, axis in enumerate("xyz"):
        start = _motorola_start(k * r_bits)
        lines.append(
            f" SG_ W_{axis} : {start}|{r_bits}@0- ({imu.RATE_LSB!r},0) [{-r_top!r}|{r_top!r}] "
            '"rad/s" Host'
        )
    lines.append(f' SG_ Seq : {_motorola_start(3 * r_bits)}|8@0+ (1,0) [0|255] "" Host')
    lines.append("")
    if robot.pose is not None:
        p_top = (2 ** (pose.BITS - 1) - 1) * pose.LSB
        lines.append(f"BO_ {robot.pose.can_id} Pose_Position: 8 Localization")
        for k, axis in enumerate("XY"):
            start = _motorola_start(k * pose.BITS)
            lines.append(
                f" SG_ {axis} : {start}|{pose.BITS}@0- ({pose.LSB!r},0) [{-p_top!r}|{p_top!r}] "
                '"m" Host'
            )
        lines.append(f' SG_ Seq : {_motorola_start(2 * pose.BITS)}|8@0+ (1,0) [0|255] "" Host')
        lines.append("")
    lines.append(
        f'CM_ BO_ {robot.imu.can_id} "Attitude of link {robot.imu.link} in the world; '
        'the rate frame follows on the next ID with the same sample counter.";'
    )
    for can_id, names, na in (
        (robot.imu.can_id, [f"Q_{a}" for a in "wxyz"], q_na),
        (robot.imu.can_id + 1, [f"W_{a}" for a in "xyz"], imu.RATE_NA),
    ):
        lines.extend(f'VAL_ {can_id} {name} {na} "not available" ;' for name in names)
    if robot.pose is not None:
        lines.append(
            f'CM_ BO_ {robot.pose.can_id} "The virtual chassis origin in the ground plane.";'
        )
        lines.extend(
            f'VAL_ {robot.pose.can_id} {axis} {pose.NA} "not available" ;' for axis in "XY"
        )
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    args = sys.argv[1:]
    sensors = "--sensors" in args
    args = [a for a in args if a != "--sensors"]
    robot = load_robot(args[0] if args else "eels")
    sys.stdout.write(build_sensor_dbc(robot) if sensors else build_dbc(robot))


if __name__ == "__main__":
    main()
