"""firmware_sim's MuJoCo plant: the studio's robot, moved by the simulated firmware over CAN."""

from __future__ import annotations

import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants.mujoco_plant import MujocoPlant, TelemetryWriter, read_telemetry
from shared.gaiteval import coefficients, evaluate
from shared.mit import ENTER_MOTOR_MODE, MitRanges, encode_commands
from shared.robot import load_robot
from studio.task.handmade import serpentoid_sidewinding_gait


def test_torque_drives_the_joint_and_stops_hold() -> None:
    robot = load_robot("eels")
    plant = MujocoPlant(robot)
    torque = np.zeros(robot.n_joints)
    torque[3] = 60.0  # bend_01
    for _ in range(100):
        plant.step(torque, 0.002)
    assert plant.position[3] > 0.1
    assert plant.time == pytest.approx(0.2)
    torque[3] = 150.0
    for _ in range(1000):
        plant.step(torque, 0.002)
    assert plant.position[3] <= 1.5 + 0.02  # the hard stop holds (soft contact: a little give)


def test_serpentoid_over_can_moves_the_robot(tmp_path: Path) -> None:
    robot = load_robot("seels")
    channel = f"mj-{uuid.uuid4()}"
    with (
        can.Bus(interface="virtual", channel=channel) as host,
        can.Bus(interface="virtual", channel=channel) as firmware_bus,
    ):
        plant = MujocoPlant(robot)
        sim = FirmwareSim(robot, firmware_bus, plant, physics_dt=plant.timestep)
        ranges = MitRanges.for_robot(robot)
        for can_id in robot.can_ids():
            host.send(
                can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
            )
        gait = coefficients(serpentoid_sidewinding_gait(robot))
        telemetry_path = tmp_path / "truth.jsonl"
        duration, rate = 12.0, 100.0
        with TelemetryWriter(telemetry_path) as telemetry:
            for cycle in range(int(duration * rate)):
                t = cycle / rate
                ramp = min(1.0, t / 2.0)  # 2 s ramp-in from the straight pose
                phi, phi_dot = evaluate(gait, t)
                frames = encode_commands(
                    ramp * phi, ramp * phi_dot, robot.control.kp, robot.control.kd, 0.0, ranges
                )
                for can_id, frame in zip(robot.can_ids(), frames, strict=True):
                    host.send(
                        can.Message(
                            arbitration_id=can_id, data=frame.tobytes(), is_extended_id=False
                        )
                    )
                sim.advance(1.0 / rate)
                telemetry.maybe_write(plant)
                while host.recv(timeout=0.0) is not None:
                    pass
    samples = read_telemetry(telemetry_path)
    assert len(samples) == pytest.approx(duration / 0.02, abs=2)
    start = next(s for s in samples if s["t"] >= 4.0)
    end = samples[-1]
    moved = np.hypot(*(np.array(end["centre_of_mass"][:2]) - start["centre_of_mass"][:2]))
    speed = moved / (end["t"] - start["t"])
    # Measured 0.553 m/s, as fast as the studio's guarded position servos (0.54 m/s).
    assert speed > 0.4, f"{speed:.2f} m/s"
    assert len(end["links"]) == robot.links.count
    assert all(node.counters.watchdog_trips == 0 for node in sim.nodes)
