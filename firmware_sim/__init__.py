"""Simulated MIT-protocol actuator firmware on a CAN bus: the robot's stand-in in tests and demos.

Imports ``shared`` and python-can only; mujoco only inside its physics plant.
"""
