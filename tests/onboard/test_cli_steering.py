"""snakegait-onboard run's steering options: --heading, --turn, --waypoint, --no-steer, parsed
and checked against the gait and the robot before anything is sent."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from onboard.cli import build_parser, choose_start_file, main, steering_line
from onboard.executor import ExecutorConfig, ExecutorConfigError
from shared.gaitfile import load_gait
from shared.robot import load_robot

ROOT = Path(__file__).resolve().parents[2]
STEERED = ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json"


def _args(*extra: str) -> list[str]:
    return ["run", "gait.json", "--keys", "k", "--robot", "eels", *extra]


def test_turns_and_waypoints_parse_into_seconds_radians_and_metres() -> None:
    args = build_parser().parse_args(
        _args("--turn", "90@15", "--waypoint", "5,0", "--waypoint", "5,-5.5")
    )
    assert args.turn == [(15.0, math.radians(90.0))]
    assert args.waypoint == [(5.0, 0.0), (5.0, -5.5)]


@pytest.mark.parametrize("bad", ["5", "5,x", "nan,1", "1,inf"])
def test_a_malformed_waypoint_is_refused_by_the_parser(bad: str) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(_args("--waypoint", bad))


def test_waypoints_need_something_that_says_where_the_robot_is() -> None:
    robot, gait = load_robot("eels"), load_gait(STEERED)
    assert gait.steering is not None and gait.steering.dead_reckoning
    config = ExecutorConfig(waypoints=((5.0, 0.0),))
    assert "through 1 waypoints" in steering_line(gait, robot, config)
    heading_only = gait.model_copy(
        update={"steering": gait.steering.model_copy(update={"dead_reckoning": False})}
    )
    no_pose = robot.model_copy(update={"pose": None})
    with pytest.raises(ExecutorConfigError, match="no position source"):
        steering_line(heading_only, no_pose, config)
    assert "waypoints" in steering_line(heading_only, robot, config)  # fixes will say it
    with pytest.raises(ExecutorConfigError, match="a waypoint needs finite"):
        ExecutorConfig(waypoints=((math.inf, 0.0),))


def test_a_route_and_a_commanded_turn_are_refused_together() -> None:
    with pytest.raises(ExecutorConfigError, match="a route sets its own headings"):
        ExecutorConfig(turns=((5.0, 1.0),), waypoints=((5.0, 0.0),))


PAIR = (
    ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma-steer2.json",
    ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma-mirror-steer.json",
)


def test_the_start_nearest_the_line_is_chosen_and_said() -> None:
    robot = load_robot("eels")
    gaits = [load_gait(path) for path in PAIR]
    right = ExecutorConfig(heading_offset=math.radians(-15.0))
    chosen, line = choose_start_file(PAIR, gaits, robot, right)
    assert chosen == 1 and line is not None
    assert line.startswith(f"start: {PAIR[1].name}, of 2") and "the line at -15.0°" in line
    left = ExecutorConfig(heading_offset=math.radians(15.0))
    assert choose_start_file(PAIR, gaits, robot, left)[0] == 0
    assert choose_start_file(PAIR[:1], gaits[:1], robot, left) == (0, None)
    # A route starts the way its first waypoint lies: 45° to the right, then to the left.
    chosen, line = choose_start_file(PAIR, gaits, robot, ExecutorConfig(waypoints=((5.0, -5.0),)))
    assert chosen == 1 and line is not None and "the first waypoint at -45.0°" in line
    assert choose_start_file(PAIR, gaits, robot, ExecutorConfig(waypoints=((5.0, 5.0),)))[0] == 0


def test_starts_are_refused_where_they_cannot_be_chosen() -> None:
    robot = load_robot("eels")
    gaits = [load_gait(path) for path in PAIR]
    with pytest.raises(ExecutorConfigError, match="chosen for steering, and --no-steer"):
        choose_start_file(PAIR, gaits, robot, ExecutorConfig(steer=False))
    no_imu = robot.model_copy(update={"imu": None})
    with pytest.raises(ExecutorConfigError, match="names no IMU"):
        choose_start_file(PAIR, gaits, no_imu, ExecutorConfig())
    # The committed steered gait was calibrated before start_error existed.
    old = load_gait(STEERED)
    assert old.steering is not None and old.steering.start_error is None
    with pytest.raises(ExecutorConfigError, match="has no steering block with a start_error"):
        choose_start_file((STEERED, PAIR[1]), [old, gaits[1]], robot, ExecutorConfig())


def test_a_start_that_fails_verification_stops_the_run_before_the_bus(
    signed: tuple[Any, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    write, keys = signed
    gait = write(json.loads(PAIR[0].read_text()), "a.json")
    unsigned = write(json.loads(PAIR[1].read_text()), "b.json", sign=False)
    argv = ["run", str(gait), "--keys", str(keys), "--robot", "eels", "--start", str(unsigned)]
    # A channel name no bus could open: reaching the bus would fail differently.
    assert main([*argv, "--interface", "socketcan", "--channel", "nosuchcan9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "b.json" in err
