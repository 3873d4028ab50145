"""The certificate is what the robot does: a gait run by the executor over CAN, on firmware_sim's
MuJoCo plant in lock-step, commands the certified replay's set-points, moves its joints as the
replay does, covers the distance, and (where the path is not chaotic) keeps the line as its
replay says.

This caught two law mismatches.  The executor sent the gait's rate as the MIT velocity feed-forward,
kd (v − q̇), which the studio's replay (and so certification) does not model; the searched SEELS
gait then ran 1.05 m off the line on the bus where its certificate says 0.14 m.  And the
studio's servos ran the description's gains exactly, where the MIT frame carries them in 12 bits
(kp 1000 arrives as 1000.244, kd 50 as 50.012): the demo's hand-made EELS formula distilled over
4 s, most of it ramp-in, went 1.216 of its replay's distance over the bus, and its replay with
the carried gains goes 4.750 m against the exact gains' 3.890 m (the bus: 4.734 m).  The
studio's servos now run the carried gains (``shared.mit.servo_gains``).

Tolerances, from measurement (2026-12-20; joints and distances with the carried gains):

* set-points: the bus's start pose is a reply, quantised to the MIT position field (p = 0
  decodes to +0.00019 rad), so the ramp-in differs by 1.9e-4 rad; after it, by 1e-13.
* joint angles: 0.010 rad (SEELS), 0.035 rad (EELS) and 0.083 rad (the 4 s formula) at most
  over the run: quantised p_des, 2 ms at zero gains while arming and the firmware's explicit PD,
  grown in the contact dynamics (with the exact gains in the replay the 4 s formula's bus joints
  led by up to 0.17 rad).  With the
  feed-forward mismatch above the same runs differ by 0.26 and 0.23 rad (and 1.016 of the
  distance, 0.98 and 0.89 m off the line): the bounds, 0.03 and 0.1 rad, part the two.
* distance: 0.999 (SEELS), 0.991 (EELS), 0.997 (the 4 s formula; 1.216 with the exact gains).
* lateral divergence: SEELS 0.158 m against 0.141 m.  An open-loop EELS gait's is chaotic: its
  heading is set by microslip, and the same bus run with 1, 5 or 20 ms more at rest before the
  ramp-in ends 2.19, 2.31, 2.24 m off against 2.28 m (replay: 2.13 m).  A line the gait does not
  hold cannot measure the law to 0.15 m, so the EELS row's law check is the joint angles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.gaits.certify import certify
from studio.sim.busrun import lockstep_bus_run
from studio.sim.replay import replay_gait

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("gait", "robot", "duration", "joint_tolerance", "lateral_tolerance"),
    [
        ("studio/zoo/gaits/seels-straight-k2h-cma.json", "seels", 17.2, 0.03, 0.15),
        ("gaits/eels-learned-fourier-k4h.json", "eels", 20.0, 0.1, None),
        # The demo's `--policy openloop --duration 4` formula (committed as the demo made it; the
        # hand-made gait's name is `handmade` now).
        ("tests/integration/data/eels-demo-openloop-4s.json", "eels", 4.0, 0.1, None),
    ],
)
def test_the_bus_run_in_lock_step_is_the_certified_replay(
    gait: str, robot: str, duration: float, joint_tolerance: float, lateral_tolerance: float | None
) -> None:
    description, loaded = load_robot(robot), load_gait(ROOT / gait)
    bus = lockstep_bus_run(description, loaded, duration)
    replay = replay_gait(loaded, description, duration=duration)
    metrics = replay.metrics()
    cycles = min(len(bus.setpoint), len(replay.setpoint) - 1)
    assert cycles >= int(duration * description.control.command_rate_hz)
    # Row k of the bus run is row k + 1 of the replay (row 0 is the pose before the ramp-in).
    setpoint_gap = np.abs(bus.setpoint[:cycles] - replay.setpoint[1 : cycles + 1]).max()
    assert setpoint_gap < 4e-4  # one LSB of the reply's position field: the start pose
    joint_gap = np.abs(bus.position[:cycles] - replay.position[1 : cycles + 1]).max()
    assert joint_gap < joint_tolerance
    assert bus.metrics["distance"] == pytest.approx(metrics.distance, rel=0.02)
    if lateral_tolerance is not None:
        assert bus.metrics["lateral_divergence"] == pytest.approx(
            metrics.lateral_divergence, abs=lateral_tolerance
        )
    assert bus.metrics["duration"] == pytest.approx(metrics.duration, abs=0.02)


def test_a_rate_feedforward_gait_runs_its_own_law_over_the_bus() -> None:
    # The executor sends v_des = the set-point's rate (shared.command_law) and the replay models
    # it as the frame carries it: the bus run is the replay of that law, and not of the other.
    description = load_robot("seels")
    gait = load_gait(ROOT / "studio/zoo/gaits/seels-straight-k2h-cma.json")
    gait = gait.model_copy(
        update={
            "schema_version": 2,
            "command_law": "rate_feedforward",
            "certificate": None,
            "duration": 8.0,
        }
    )
    certified = certify(gait, description)
    assert certified.passed, certified.reasons
    duration = 8.0
    bus = lockstep_bus_run(description, certified.gait, duration)
    replay = replay_gait(certified.gait, description, duration=duration)
    other = replay_gait(gait.model_copy(update={"command_law": "position"}), description, duration)
    cycles = min(len(bus.setpoint), len(replay.setpoint) - 1)
    rows = slice(1, cycles + 1)
    assert np.abs(bus.setpoint[:cycles] - replay.setpoint[rows]).max() < 4e-4
    joint_gap = np.abs(bus.position[:cycles] - replay.position[rows]).max()
    other_gap = np.abs(bus.position[:cycles] - other.position[rows]).max()
    assert joint_gap < 0.03 < other_gap
    assert bus.metrics["distance"] == pytest.approx(replay.metrics().distance, rel=0.01)
