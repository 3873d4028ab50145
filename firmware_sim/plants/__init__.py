"""What the simulated actuators move: ``ideal`` (numpy only) here; the MuJoCo plant comes with
the rest of the firmware_sim issue in ``firmware_sim.plants.mujoco_plant``."""

from firmware_sim.plants.ideal import IdealPlant

__all__ = ["IdealPlant"]
