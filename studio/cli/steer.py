"""``snakegait-studio steer``: give a gait a calibrated steering block, certify it, write it."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from shared.gaitfile import GaitFile, load_gait, save_gait
from shared.robot import load_robot
from studio.cli.args import add_robot, taper_values
from studio.cli.gait import certify_or_raise
from studio.errors import ConfigError
from studio.gaits.mirror import mirror_image
from studio.gaits.steering import FIX_TIME_CONSTANT, SHAPE_LIMITS, Calibration, add_steering


def add_steer_command(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    steer = commands.add_parser(
        "steer",
        help="give a gait a calibrated steering block (schema 2) and certify it",
        description=(
            "Adds a steering input u to GAIT: the bends' offsets moved by u rad times a taper from "
            "-1 at the head to +1 at the tail (offset, the default; --taper gives any other), "
            "or an amplitude taper on the bends (shrink: for u > 0 the head's bends shrink, for "
            "u < 0 the tail's; symmetric: the other end grows too), |u| ≤ --u-max, "
            "|u̇| ≤ --u-rate, |ü| ≤ --u-accel. Slows the gait just enough for "
            "the steered set-points' proved rate bound to fit the robot's limit, measures turn "
            "rate and speed at constant u over [-u_max, u_max] and the travel angle in the "
            "replay, picks PI gains for a closed loop of --settle-periods gait periods, "
            "certifies the steered gait over every admissible u(t) and writes it. Sign it next."
        ),
        epilog="example: snakegait-studio steer gaits/eels-learned-fourier-k4h.json --robot eels",
    )
    steer.add_argument("gait", type=Path, help="gait .json to steer (any schema)")
    add_robot(steer)
    steer.add_argument("--out", type=Path, help="where to write (default: GAIT-steer.json)")
    steer.add_argument("--shape", choices=tuple(SHAPE_LIMITS), default="offset")
    steer.add_argument(
        "--axis",
        choices=("y", "z"),
        help="taper only the bends about this axis of their link (SEELS: z, its yaw joints; "
        "default every bend)",
    )
    steer.add_argument(
        "--taper",
        type=taper_values,
        metavar="V,V,…",
        help="the shape's taper along the steered bends, one value within ±1 per bend from the "
        "head to the tail (default linear from -1 to +1); e.g. a step, -1 on the head's half "
        "and +1 on the tail's, bends the body into an arc that turns it more nearly on the spot",
    )
    limits = "; ".join(f"{k} {v[0]:g}, {v[1]:g}, {v[2]:g}" for k, v in SHAPE_LIMITS.items())
    steer.add_argument("--u-max", type=float, help=f"|u| bound (default by shape: {limits})")
    steer.add_argument("--u-rate", type=float, help="|u̇| bound, 1/s (default by shape)")
    steer.add_argument("--u-accel", type=float, help="|ü| bound, 1/s² (default by shape)")
    steer.add_argument(
        "--settle-periods",
        type=float,
        default=1.5,
        help="closed-loop time constant in gait periods (default 1.5)",
    )
    steer.add_argument(
        "--calibrate-s", type=float, default=20.0, help="s of gait per calibration replay (20)"
    )
    steer.add_argument(
        "--required",
        action="store_true",
        help="the gait may not run without a heading: the executor takes the safe stop instead",
    )
    steer.add_argument(
        "--from-running",
        action="store_true",
        help="steer from RUNNING on, not from the ramp-in (a gait whose ramp-in does not "
        "certify with steering)",
    )
    steer.add_argument(
        "--heading-only",
        action="store_true",
        help="without position fixes hold the line's heading only (default: also its "
        "dead-reckoned cross-track, so the offset gathered turning onto the line is steered back)",
    )
    steer.add_argument(
        "--travel-from-fixes",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with position fixes, learn the travel angle from them instead of holding the "
        "calibration's (a world that turns the direction of travel, e.g. other ground contact, "
        "is then followed without a standing offset; default on: the searched EELS pair keeps "
        "0.25 m in 42 of 50 unknown worlds with it, 39 without)",
    )
    steer.add_argument(
        "--fix-time-constant",
        type=float,
        metavar="S",
        help="with position fixes, s over which they correct the dead-reckoned position (a "
        "complementary filter: a loop on the raw fixes swings, as the path answers a heading "
        f"change late); 0: each fix as it is (default {FIX_TIME_CONSTANT:g}, 0 with "
        "--heading-only)",
    )
    steer.add_argument(
        "--mirror",
        action="store_true",
        help="steer GAIT's time-reversed mirror image instead (studio.gaits.mirror): the same "
        "way of travel, its ramp-in turning the body the other way; given to the robot with "
        "GAIT as a second start (snakegait-onboard run GAIT-steer.json --start "
        "GAIT-mirror-steer.json), the one nearer the line runs (default out: "
        "GAIT-mirror-steer.json)",
    )
    steer.add_argument("--replay-duration", type=float, help="certify: s of a periodic gait")


def calibration_table(calibration: Calibration) -> str:
    lines = [f"{'u':>7} {'turn °/s':>9} {'speed m/s':>10}"]
    for point in calibration.points:
        lines.append(
            f"{point.u:>+7.3f} {math.degrees(point.turn_rate):>+9.2f} {point.speed:>10.3f}"
        )
    lines.append(
        f"slope {math.degrees(calibration.slope):+.2f} °/s per unit u; travel angle "
        f"{math.degrees(calibration.travel_angle):+.1f}° from the chassis axis; the line "
        f"{math.degrees(calibration.line_heading):+.1f}° from the chassis heading at arming"
    )
    along, left = calibration.ramp_in_displacement
    lines.append(
        f"the ramp-in leaves it {along:+.2f} m along and {left:+.2f} m left of its heading at "
        "arming (dead reckoning starts there)"
    )
    return "\n".join(lines)


def main_steer(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    gait = load_gait(args.gait)
    suffix = "-mirror-steer" if args.mirror else "-steer"
    out = args.out or args.gait.with_name(f"{args.gait.stem}{suffix}.json")
    if out.exists():
        raise ConfigError(f"{out} exists; give another --out or remove it")
    if args.mirror:
        gait = mirror_image(gait, robot)
        print(f"the time-reversed mirror image of {args.gait.name}: {gait.gait_id}")
    print(f"steer {gait.gait_id} on {robot.name}: calibrating ({5} constant-u replays) …")
    steered, calibration, factor = add_steering(
        gait,
        robot,
        shape=args.shape,
        u_max=args.u_max,
        u_rate_max=args.u_rate,
        u_accel_max=args.u_accel,
        settle_periods=args.settle_periods,
        duration=args.calibrate_s,
        required=args.required,
        steer_in_ramp_in=not args.from_running,
        axis=args.axis,
        dead_reckoning=not args.heading_only,
        travel_from_fixes=args.travel_from_fixes,
        taper=args.taper,
        fix_time_constant=args.fix_time_constant,
    )
    print(calibration_table(calibration))
    if factor < 1.0:
        print(f"frequencies × {factor:.4f}: the headroom the steered rate bound needs")
    block = steered.steering
    if block is None:
        raise ConfigError(f"{steered.gait_id}: no steering block was made")
    print(
        f"gains kp {block.kp:.3f} /rad, ki {block.ki:.4f} /(rad·s), averaged over "
        f"{block.period:.3f} s; heading error when RUNNING begins on the gait's line "
        f"{math.degrees(block.start_error or 0.0):+.1f}° (start_error); certifying over every "
        "admissible u(t) …"
    )
    certified: GaitFile = certify_or_raise(steered, robot, args.replay_duration).gait
    save_gait(certified, out)
    print(f"wrote {out} (certified; sign it: snakegait-studio sign {out} --key KEY)")
    return 0
