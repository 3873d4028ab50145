"""The certificate is what the robot does: a gait run by the executor over CAN, on firmware_sim's
MuJoCo plant in lock-step, commands the certified replay's set-points, moves its joints as the
replay does, covers the distance, and (where the path is not chaotic) keeps the line as its
replay says.

This caught two law mismatches.  The executor sent the gait's rate as the MIT velocity feed-forward,
kd (v − q̇), which the studio's replay (and so certification) does not model; the searched SEELS
gait then ran 1.05 m off the line on the bus where its certificate says 0.14 m.  And the
studio's servos ran the description's gains exactly, where the MIT frame carries them in 12 bits
(kp 1000 arrives as 1000.244, kd 50 as 50.012); they now run the carried gains
(``shared.mit.servo_gains``).  (The 4 s formula that showed it, 1.216 of its replay over the
bus, is a two-path gait, below: the exact gains' replay, 3.890 m, is its lower path.)  Since
2026-12-22 firmware_sim's plant runs the firmware's law as a law of the joint state, integrated
as the studio's servo is (``firmware_sim.torque``), where it held each step's torque fixed.

Tolerances, from measurement (2026-12-22):

* set-points: the bus's start pose is a reply, quantised to the MIT position field (p = 0
  decodes to +0.00019 rad), so the ramp-in differs by 1.9e-4 rad; after it, by 1e-13.
* joint angles: 0.008 rad (SEELS) and 0.027 rad (EELS) at most over the run (0.012 and 0.038
  before the executor's t_ff cancelled the push of the velocity field's zero,
  ``shared.mit.still_torque``; 0.010 and 0.035 with the plant holding each step's torque):
  quantised p_des, 2 ms at zero gains while arming, grown in the contact dynamics.  With the
  feed-forward mismatch above the same runs differ by 0.26 and 0.23 rad (and 1.016 of the
  distance, 0.98 and 0.89 m off the line): the bounds, 0.03 and 0.1 rad, part the two.
* distance: 1.0000 (SEELS), 0.995 (EELS); 1e-5 rad on the offsets moves their replays within
  1.0000–1.0003 and 0.996–1.0005.
* lateral divergence: SEELS 0.182 m against 0.176 m (nudged replays: 0.10–0.19 m).  An open-loop
  EELS gait's is chaotic: its heading is set by microslip (nudged replays 1.34–2.14 m against
  2.00 m), so the EELS row's law check is the joint angles.
* the demo's 4 s formula is not one path at all (its own test below).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.gaitfile import GaitFile, load_gait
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


def _nudged(gait: GaitFile, rng: np.random.Generator, size: float) -> GaitFile:
    """``gait`` with every joint's offset moved by a normal draw of ``size`` rad."""
    joints = tuple(
        joint.model_copy(update={"offset": joint.offset + float(rng.normal(0.0, size))})
        for joint in gait.form.joints
    )
    return gait.model_copy(update={"form": gait.form.model_copy(update={"joints": joints})})


def test_the_4s_formula_on_the_bus_lands_where_its_replay_can() -> None:
    """The demo's ``--policy openloop --duration 4`` formula (committed as the demo made it; the
    hand-made gait's name is ``handmade`` now) has a replay that is not one path: 1e-5 rad on
    its offsets, less than the bus's own start pose differs by (7e-5 rad after one cycle), sends
    it 0.82 or 1.00 of its distance (12 draws: 0.816–1.007).  A bus run can only be asked to land
    inside that spread, and it does; the servo-gain mismatch found on it (1.216 of the replay)
    lies outside.  The set-points are still the replay's.  (Measured: the bus 0.989 of the
    replay; 0.823 before the executor cancelled the velocity field's zero push, the lower path.)"""
    description = load_robot("eels")
    loaded = load_gait(ROOT / "tests/integration/data/eels-demo-openloop-4s.json")
    bus = lockstep_bus_run(description, loaded, 4.0)
    replay = replay_gait(loaded, description, duration=4.0)
    cycles = min(len(bus.setpoint), len(replay.setpoint) - 1)
    assert cycles >= int(4.0 * description.control.command_rate_hz)
    setpoint_gap = np.abs(bus.setpoint[:cycles] - replay.setpoint[1 : cycles + 1]).max()
    assert setpoint_gap < 4e-4
    rng = np.random.default_rng(0)
    distances = [replay.metrics().distance] + [
        replay_gait(_nudged(loaded, rng, 1e-5), description, duration=4.0).metrics().distance
        for _ in range(12)
    ]
    assert max(distances) / min(distances) > 1.1  # the spread this test is about
    assert 0.98 * min(distances) <= bus.metrics["distance"] <= 1.02 * max(distances)
