"""The bus run in lock-step: ``snakegait-onboard``'s executor and firmware_sim's MuJoCo plant on
one python-can virtual bus, firmware_sim stepped to each cycle's deadline, every frame crossing
the bus as in the demo and no command landing late; and the path metrics of link centres, which
the demo's real-time bus run shares (:func:`bus_metrics`, from firmware_sim's telemetry file).

Used by ``tests/integration/test_bus_is_the_certificate.py`` and ``benchmarks/bus_fidelity.py``
to hold a bus run against the certified replay (``studio.sim.replay``).  Units: m, s, rad.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import numpy.typing as npt

from firmware_sim.bus import FirmwareSim
from firmware_sim.faults import FaultInjector, FaultsFile
from firmware_sim.imu import ImuErrors
from firmware_sim.plants.mujoco_plant import MujocoPlant, read_telemetry
from firmware_sim.pose import PoseErrors
from onboard.executor import Executor, ExecutorConfig, FaultError
from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.errors import StudioError
from studio.sim.physics import SnakePhysics
from studio.sim.replay import line_coordinates, link_centre

FloatArray = npt.NDArray[np.float64]


def path_metrics(links: npt.ArrayLike, masses: FloatArray, duration: float) -> dict[str, float]:
    """Distance along the line, speed and lateral divergence of link centres (time, link, 3)
    over ``duration`` s; the line starts at the first sample's chassis origin."""
    along, across = line_coordinates(link_centre(np.asarray(links), masses))
    return {
        "duration": duration,
        "distance": float(along[-1]),
        "speed": float(along[-1]) / duration,
        "lateral_divergence": float(np.abs(across).max()),
    }


@dataclass(frozen=True)
class BusRun:
    """What a lock-step bus run did, one row per command cycle from arming, ``(time, ...)``."""

    metrics: dict[str, float]  # path_metrics of the plant's ground truth
    setpoint: FloatArray  # (cycle, joint) rad, the executor's guarded set-points as sent
    position: FloatArray  # (cycle, joint) rad, the plant's joint angles at each cycle's end
    steering: FloatArray  # (cycle,) the steering input u the executor applied (0: open-loop)
    links: FloatArray  # (cycle + 1, link, 3) m, the plant's link centres from arming on
    events: tuple[tuple[str, str], ...]  # the executor's (kind, line) events
    fault: str | None  # the FAULT's reason, when the run ended in one (after its safe stop)


def bus_metrics(telemetry: Path, robot: RobotDescription, run_start: float) -> dict[str, float]:
    """Distance, speed and lateral divergence of the bus run from firmware_sim's ground truth;
    the line starts where the robot was when the run began (``run_start``, simulated s)."""

    rows = read_telemetry(telemetry)
    t = np.array([r["t"] for r in rows])
    links = np.array([r["links"] for r in rows])
    masses = SnakePhysics(robot).link_masses()
    keep = t >= run_start - 1e-9
    if keep.sum() < 2:
        raise StudioError(f"{telemetry}: no ground truth after the run started")
    return path_metrics(links[keep], masses, float(t[keep][-1] - t[keep][0]))


def lockstep_bus_run(
    robot: RobotDescription,
    gait: GaitFile,
    duration: float | None = None,
    config: ExecutorConfig | None = None,
    imu_errors: ImuErrors | None = None,
    faults: FaultsFile | None = None,
    pose_errors: PoseErrors | None = None,
    raise_fault: bool = True,
) -> BusRun:
    """Run ``gait`` for ``duration`` s of gait (default: the file's) over the bus in lock-step.

    Row k of the set-points is cycle k's command and row k of the positions the plant's angles
    one period later, as row k + 1 of a :class:`~studio.sim.replay.Replay` is; the metrics are
    sampled every cycle from arming, so they compare with the gait's certified replay.
    ``config`` is the executor's (steering on by default); ``imu_errors`` and ``faults`` are
    firmware_sim's (its IMU is on whenever the description names one; ``pose_errors`` turns
    its position source on).  Raises
    ``onboard.executor.FaultError`` if the executor faults (after its safe stop), unless
    ``raise_fault`` is False: then the run's ``fault`` says why."""
    channel = f"lockstep-{uuid.uuid4()}"
    host = can.Bus(interface="virtual", channel=channel)
    firmware = can.Bus(interface="virtual", channel=channel)
    setpoints: list[FloatArray] = []
    positions: list[FloatArray] = []
    try:
        plant = MujocoPlant(robot)
        sim = FirmwareSim(
            robot,
            firmware,
            plant,
            physics_dt=plant.timestep,
            faults=None if faults is None else FaultInjector(faults),
            imu_errors=imu_errors or ImuErrors(),
            pose_errors=pose_errors,
        )
        links: list[FloatArray] = []
        steering: list[float] = []
        events: list[tuple[str, str]] = []

        def sample(executor: Executor) -> None:
            links.append(np.array(plant.ground_truth()["links"]))
            setpoints.append(np.array(executor.command))
            steering.append(executor.u)

        def advance_to(deadline: float) -> None:
            sim.advance_to(deadline)
            if len(positions) < len(setpoints):
                positions.append(np.array(plant.position))

        executor = Executor(
            robot,
            gait,
            host,
            config=config or ExecutorConfig(),
            clock=lambda: sim.time,
            wait=advance_to,
            on_cycle=sample,
            on_event=lambda kind, line: events.append((kind, line)),
        )
        fault = None
        try:
            executor.arm()
            links.append(np.array(plant.ground_truth()["links"]))
            executor.run(duration=duration)
        except FaultError as exc:
            if raise_fault:
                raise
            fault = str(exc)
    finally:
        host.shutdown()
        firmware.shutdown()
    count = len(positions)
    masses = SnakePhysics(robot).link_masses()
    return BusRun(
        metrics=path_metrics(links, masses, max(executor.stats.cycles, 1) * executor.dt),
        setpoint=np.array(setpoints[:count]),
        position=np.array(positions),
        steering=np.array(steering),
        links=np.array(links),
        events=tuple(events),
        fault=fault,
    )
