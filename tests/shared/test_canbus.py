"""shared.canbus: the daemons' one set of bus options; a bus that cannot open, refused by name."""

from __future__ import annotations

import argparse

import can
import pytest

from shared.canbus import INTERFACE, BusOpenError, add_bus_arguments, open_bus


def test_each_daemon_keeps_its_own_channel_default_and_shares_the_rest() -> None:
    robot, sim = argparse.ArgumentParser(), argparse.ArgumentParser()
    add_bus_arguments(robot, channel="can0")
    add_bus_arguments(sim, channel="vcan0")
    assert vars(robot.parse_args([])) == {"interface": INTERFACE, "channel": "can0"}
    assert vars(sim.parse_args([])) == {"interface": INTERFACE, "channel": "vcan0"}
    given = robot.parse_args(["--interface", "unixcan", "--channel", "@bench"])
    assert (given.interface, given.channel) == ("unixcan", "@bench")
    assert "default can0" in robot.format_help() and "CAN bus" in robot.format_help()


def test_a_bus_python_can_opens_is_returned() -> None:
    with (
        open_bus("virtual", "shared-canbus-test") as bus,
        open_bus("virtual", "shared-canbus-test") as other,
    ):
        bus.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        received = other.recv(timeout=1.0)
    assert received is not None and received.arbitration_id == 0x123


@pytest.mark.parametrize(
    ("interface", "channel"), [("nosuchinterface", "x"), ("socketcan", "nosuchcan9")]
)
def test_a_bus_that_cannot_open_is_refused_naming_interface_and_channel(
    interface: str, channel: str
) -> None:
    with pytest.raises(BusOpenError, match=f"^cannot open {interface}:{channel}: "):
        open_bus(interface, channel)
