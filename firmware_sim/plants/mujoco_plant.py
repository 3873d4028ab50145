"""The ``mujoco`` plant: the whole robot, from the same MJCF text the studio loads.

Built by ``shared.mjcf.build_mjcf(robot, "motor")``: each joint's actuator runs its node's torque
law (``firmware_sim.torque``) over every physics step (2 ms, the description's timestep), as
the studio's position servo runs the same law, so a lock-step bus run and the studio's replay
integrate one physics the same way; the joint limits are the hard
stops, ground contact is isotropic.  It also publishes what CAN cannot carry — base pose, centre
of mass, link centres — through :meth:`MujocoPlant.ground_truth`, which :class:`TelemetryWriter`
appends to a JSON-lines file for evaluation and viewing.

This is the one firmware_sim module that imports mujoco (needs ``mujoco``; the lighter
``mujoco-core`` distribution provides the same module).
"""

from __future__ import annotations

import json
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

import numpy as np
import numpy.typing as npt

from firmware_sim.torque import TorqueLaw
from shared.mjcf import build_mjcf
from shared.robot import RobotDescription

try:
    import mujoco
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError(
        "the mujoco plant needs MuJoCo: pip install 'snakegait[studio]' (or mujoco-core)"
    ) from exc

FloatArray = npt.NDArray[np.float64]


class MujocoPlant:
    """The robot in MuJoCo, driven joint by joint with torques (N·m)."""

    def __init__(self, robot: RobotDescription) -> None:
        self.robot = robot
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(robot, "motor"))
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)
        names = robot.joint_names
        joints = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self._qpos = np.array([self.model.jnt_qposadr[j] for j in joints])
        self._qvel = np.array([self.model.jnt_dofadr[j] for j in joints])
        self._actuators = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
        )
        self._sites = np.array(
            [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"link_{k:02d}_centre")
                for k in range(robot.links.count)
            ]
        )
        self._bodies = np.array(
            [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"link_{k:02d}")
                for k in range(robot.links.count)
            ]
        )
        self._velocity = np.zeros(6)
        mujoco.mj_forward(self.model, self.data)
        self._substeps_left = 0.0

    @property
    def position(self) -> FloatArray:
        return np.array(self.data.qpos[self._qpos])

    @property
    def velocity(self) -> FloatArray:
        return np.array(self.data.qvel[self._qvel])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, law: TorqueLaw, dt: float) -> None:
        """Run the nodes' ``law`` for ``dt`` s, in whole physics steps (the rest carries).

        Each joint's actuator is affine in its state (``shared.mjcf``'s ``motor`` kind): the
        law's constant is its control, its stiffness and damping the bias terms, its limit the
        force range, so MuJoCo's integrator treats the damping as it treats the studio's
        position servo."""
        actuators = self._actuators
        self.data.ctrl[actuators] = law.constant
        self.model.actuator_biasprm[actuators, 1] = -law.stiffness
        self.model.actuator_biasprm[actuators, 2] = -law.damping
        self.model.actuator_forcerange[actuators, 0] = -law.limit
        self.model.actuator_forcerange[actuators, 1] = law.limit
        self._substeps_left += dt / self.timestep
        steps = int(self._substeps_left + 1e-9)
        if steps:
            mujoco.mj_step(self.model, self.data, nstep=steps)
            self._substeps_left -= steps

    def link_attitude(self, link: int) -> FloatArray:
        """World attitude of link ``link`` (w, x, y, z): what an IMU fixed to it senses."""
        return np.array(self.data.xquat[self._bodies[link]])

    def link_angular_velocity(self, link: int) -> FloatArray:
        """Angular velocity of link ``link`` in its own axes, rad/s (a gyro's reading)."""
        body = mujoco.mjtObj.mjOBJ_BODY
        mujoco.mj_objectVelocity(
            self.model, self.data, body, int(self._bodies[link]), self._velocity, 1
        )
        return np.array(self._velocity[:3])

    def chassis_origin(self) -> FloatArray:
        """The links' mean centre in the world, m (what a localization system would report)."""
        return np.array(self.data.site_xpos[self._sites].mean(axis=0))

    def hold(self, joint: int, position: float) -> None:
        self.data.qpos[self._qpos[joint]] = position
        self.data.qvel[self._qvel[joint]] = 0.0

    def ground_truth(self) -> dict[str, Any]:
        """What CAN cannot carry: base pose (head link), centre of mass, link centres (m)."""
        return {
            "t": self.time,
            "base_position": self.data.qpos[:3].tolist(),
            "base_quaternion": self.data.qpos[3:7].tolist(),
            "centre_of_mass": self.data.subtree_com[1].tolist(),
            "links": self.data.site_xpos[self._sites].round(5).tolist(),
            "joint_positions": self.position.round(6).tolist(),
        }


def read_telemetry(path: str | Path) -> list[dict[str, Any]]:
    """The samples :class:`TelemetryWriter` wrote to ``path``, in order (the one reader of a
    ``telemetry.jsonl``: :meth:`MujocoPlant.ground_truth`'s fields)."""
    with Path(path).open(encoding="utf-8") as lines:
        return [json.loads(line) for line in lines if line.strip()]


class TelemetryWriter:
    """Ground truth as JSON lines, one sample every ``period`` s of simulated time
    (:func:`read_telemetry` reads them back)."""

    def __init__(self, path: str | Path, period: float = 0.02) -> None:
        self.path = Path(path)
        self.period = period
        self._next = 0.0
        self._file: TextIO = self.path.open("w", encoding="utf-8")

    def maybe_write(self, plant: MujocoPlant) -> None:
        if plant.time + 1e-12 >= self._next:
            self._file.write(json.dumps(plant.ground_truth()) + "\n")
            self._next = plant.time + self.period

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
