"""The contracts the studio and the robot both speak.

Robot descriptions (:mod:`shared.robot`), the gait-file schema (:mod:`shared.gaitfile`) and its
evaluator (:mod:`shared.gaiteval`), minisign signatures (:mod:`shared.minisign`), the MIT actuator
CAN codec (:mod:`shared.mit`) with its DBC file (:mod:`shared.dbc`), and the robot description →
MJCF text builder (:mod:`shared.mjcf`).  Depends on numpy, pydantic and cryptography only.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("snakegait")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
