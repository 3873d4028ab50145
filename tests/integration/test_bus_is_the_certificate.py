"""The certificate is what the robot does: a gait run by the executor over CAN, on firmware_sim's
MuJoCo plant in lock-step, covers the distance and keeps the line as its certified replay says.

This caught a law mismatch: the executor sent the gait's rate as the MIT velocity feed-forward,
kd (v − q̇), which the studio's replay (and so certification) does not model; the searched SEELS
gait then ran 1.05 m off the line on the bus where its certificate says 0.14 m."""

from __future__ import annotations

from pathlib import Path

import pytest

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.demo import lockstep_bus_run
from studio.sim.replay import replay_gait

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("gait", "robot", "duration"),
    [
        ("studio/zoo/gaits/seels-straight-k2h-cma.json", "seels", 17.2),
        ("gaits/eels-learned-fourier-k4h.json", "eels", 20.0),
    ],
)
def test_the_bus_run_in_lock_step_is_the_certified_replay(
    gait: str, robot: str, duration: float
) -> None:
    description, loaded = load_robot(robot), load_gait(ROOT / gait)
    bus = lockstep_bus_run(description, loaded, duration)
    replay = replay_gait(loaded, description, duration=duration).metrics()
    # Measured: distance 0.999 and 0.996 of the replay's, lateral within 0.12 m (0.01 for SEELS).
    assert bus["distance"] == pytest.approx(replay.distance, rel=0.02)
    assert bus["lateral_divergence"] == pytest.approx(replay.lateral_divergence, abs=0.15)
    assert bus["duration"] == pytest.approx(replay.duration, abs=0.02)
