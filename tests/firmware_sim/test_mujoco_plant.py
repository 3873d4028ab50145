"""firmware_sim's MuJoCo plant: the studio's robot, moved by the simulated firmware over CAN."""

from __future__ import annotations

import uuid
from pathlib import Path

import can
import mujoco
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.plants.mujoco_plant import MujocoPlant, TelemetryWriter, read_telemetry
from firmware_sim.torque import TorqueLaw
from shared.gaiteval import coefficients, evaluate
from shared.mit import ENTER_MOTOR_MODE, MitRanges, encode_commands, servo_gains
from shared.mjcf import build_mjcf
from shared.robot import load_robot
from studio.task.handmade import serpentoid_sidewinding_gait


def test_torque_drives_the_joint_and_stops_hold() -> None:
    robot = load_robot("eels")
    plant = MujocoPlant(robot)
    torque = np.zeros(robot.n_joints)
    torque[3] = 60.0  # bend_01
    for _ in range(100):
        plant.step(TorqueLaw.fixed(torque), 0.002)
    assert plant.position[3] > 0.1
    assert plant.time == pytest.approx(0.2)
    torque[3] = 150.0
    for _ in range(1000):
        plant.step(TorqueLaw.fixed(torque), 0.002)
    assert plant.position[3] <= 1.5 + 0.02  # the hard stop holds (soft contact: a little give)


@pytest.mark.parametrize("name", ["eels", "seels"])
def test_under_the_firmwares_law_the_plant_is_the_studios_position_servo(name: str) -> None:
    """The nodes' PD law handed to the plant as a law of the joint state
    (``firmware_sim.torque``) moves the robot as the studio's position servo does with the same
    set-points: the same force, its damping integrated the same (implicit) way.  Held as one
    torque over each step instead (the law taken at the step's start, what the plant did before),
    the two part by far more."""
    robot = load_robot(name)
    kp, kd = servo_gains(robot)
    limit = np.array([joint.torque_limit for joint in robot.joints])
    servo = mujoco.MjModel.from_xml_string(build_mjcf(robot, "position"))
    index = np.arange(robot.n_joints)

    def target(t: float) -> tuple[np.ndarray, np.ndarray]:
        w = 2 * np.pi * 0.8
        return 0.4 * np.sin(w * t + 0.7 * index), 0.4 * w * np.cos(w * t + 0.7 * index)

    def gaps(held_torque: bool) -> float:
        data = mujoco.MjData(servo)
        plant = MujocoPlant(robot)
        worst = 0.0
        for step in range(750):  # 1.5 s
            p, v = target(step * plant.timestep)
            data.ctrl[:] = p + kd / kp * v
            mujoco.mj_step(servo, data)
            law = TorqueLaw(kp * p + kd * v, kp, kd, limit)
            if held_torque:
                held = law.torque(plant.position, plant.velocity)
                law = TorqueLaw.fixed(held, float(limit.max()))
            plant.step(law, plant.timestep)
            joints = data.qpos[servo.jnt_qposadr[1:]]
            worst = max(worst, float(np.abs(plant.position - joints).max()))
        return worst

    assert gaps(held_torque=False) < 1e-12
    assert gaps(held_torque=True) > 1e-3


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
