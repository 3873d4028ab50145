"""The CAN bus as both daemons open it: their ``--interface`` / ``--channel`` options (one
argument group, as python-can's ``can/cli.py`` shares its bus arguments) and the bus opened from
them, a refusal that names the interface and channel.

The robot's executor defaults to ``can0``, firmware_sim to ``vcan0`` (it stands in for hardware
on a virtual bus); both default to python-can's ``socketcan`` interface, and both take
``unixcan`` (``shared/unixcan.py``) where the kernel has no CAN.
"""

from __future__ import annotations

import argparse

import can

from shared.errors import SnakegaitError

INTERFACE = "socketcan"


class BusOpenError(SnakegaitError):
    """A CAN bus that python-can cannot open; the message names interface and channel."""


def add_bus_arguments(parser: argparse.ArgumentParser, channel: str) -> None:
    """``--interface`` (default :data:`INTERFACE`) and ``--channel`` (default ``channel``)."""
    group = parser.add_argument_group("CAN bus")
    group.add_argument(
        "--interface",
        default=INTERFACE,
        help=f"python-can interface (default {INTERFACE}; unixcan between processes where the "
        "kernel has no CAN)",
    )
    group.add_argument("--channel", default=channel, help=f"python-can channel (default {channel})")


def open_bus(interface: str, channel: str) -> can.BusABC:
    """The bus python-can opens for ``interface`` and ``channel``.  Raises BusOpenError when it
    cannot (no such interface or device, no permission, an interface this host lacks)."""
    try:
        return can.Bus(interface=interface, channel=channel)
    except (can.CanError, OSError, ValueError, NotImplementedError) as exc:
        raise BusOpenError(f"cannot open {interface}:{channel}: {exc}") from exc
