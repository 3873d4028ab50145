"""The executor runs only what a certificate covers: the robot's certified command rate, and no
more gait than the certificate's closed-loop replay ran.

Before: ``--rate-hz`` took any rate (``tracking_error_cycles = 10`` means 0.1 s only at the
100 Hz the studio certifies at), and a gait of 30 s whose replay covered 17 s verified and ran
all 30 s (``studio/zoo/gaits/seels-straight-k2h-cma.json``: 0.14 m off its line certified, 0.85 m
in its whole 30 s replay)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.cli import main
from onboard.executor import Executor, ExecutorConfig, ExecutorConfigError, State
from shared.gaitfile import parse_gait
from shared.robot import description_hash, load_robot
from tests.certified import certify_by_hand

from .test_executor import EchoBus
from .test_executor_arming import LockStep, PoseBus

ROBOT = load_robot("eels")


def _certified(example: dict[str, Any], duration: float | str, replayed: float) -> dict[str, Any]:
    """The example gait with ``duration``, certified (by hand) over a replay of ``replayed`` s,
    ramps included (1 s each)."""
    data = certify_by_hand(dict(example, duration=duration, ramp_in=1.0, ramp_out=1.0))
    data["certificate"]["replay"]["duration"] = replayed
    return data


def test_the_executor_refuses_any_rate_but_the_certified_one(
    example_gait_dict: dict[str, Any],
) -> None:
    gait = parse_gait(json.dumps(example_gait_dict))
    with pytest.raises(ExecutorConfigError, match=r"rate 200 Hz: .* certified at 100 Hz"):
        Executor(ROBOT, gait, EchoBus(), ExecutorConfig(rate_hz=200.0))
    assert Executor(ROBOT, gait, EchoBus(), ExecutorConfig(rate_hz=100.0)).dt == 0.01
    assert Executor(ROBOT, gait, EchoBus()).rate_hz == ROBOT.control.command_rate_hz


def test_the_rate_is_in_the_hashed_description() -> None:
    other = ROBOT.model_copy(
        update={"control": ROBOT.control.model_copy(update={"command_rate_hz": 200.0})}
    )
    assert description_hash(other) != description_hash(ROBOT)


def test_a_gait_longer_than_its_certified_replay_is_refused(  # type: ignore[no-untyped-def]
    signed, example_gait_dict, capsys
) -> None:
    write, keys = signed
    short = write(_certified(example_gait_dict, 30.0, 19.6), "short.json")
    code = main(["verify", str(short), "--keys", str(keys), "--robot", "eels"])
    err = capsys.readouterr().err
    assert code == 2
    assert "replay covered 17.60 s of gait, but the file runs 30.00 s" in err
    whole = write(_certified(example_gait_dict, 30.0, 32.0), "whole.json")
    assert main(["verify", str(whole), "--keys", str(keys), "--robot", "eels"]) == 0


def test_a_periodic_gait_ends_at_its_certified_span(example_gait_dict: dict[str, Any]) -> None:
    gait = parse_gait(json.dumps(_certified(example_gait_dict, "periodic", 2.5)))
    assert gait.certified_span == pytest.approx(0.5)
    phases: list[str] = []
    clock = LockStep()
    bus = PoseBus(np.zeros(ROBOT.n_joints))  # an ideal actuator: follows every command
    executor = Executor(
        ROBOT, gait, bus, clock=clock, wait=clock.wait, on_event=lambda k, line: phases.append(line)
    )
    executor.arm()
    executor.run(duration=10.0)  # asked for 10 s: the certificate covers 0.5 s
    assert executor.state == State.IDLE
    # 1 s ramp-in + 0.5 s of gait + 1 s ramp-out, at 100 Hz (+1 cycle per phase boundary).
    assert executor.stats.cycles == pytest.approx(250, abs=3)
    assert any("-> RAMP_OUT" in line for line in phases)


def test_certified_span_needs_a_certificate(example_gait_dict: dict[str, Any]) -> None:
    assert parse_gait(json.dumps(example_gait_dict)).certified_span is None


def test_the_cli_refuses_another_rate_before_the_bus(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["run", str(tmp_path / "g.json"), "--keys", str(tmp_path), "--robot", "eels"]
    assert main([*argv, "--interface", "virtual", "--rate-hz", "1000"]) == 2
    err = capsys.readouterr().err
    assert "--rate-hz 1000: eels's gaits are certified at 100 Hz" in err
