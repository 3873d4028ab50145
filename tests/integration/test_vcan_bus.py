"""Real SocketCAN: two processes exchange standard and CAN FD frames on vcan0.

Runs inside the vcan harness (``make test-vcan``), which provides vcan0/vcan1 natively or by
booting User-Mode Linux; there a missing vcan fails the test instead of skipping it.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import can
import pytest

pytestmark = pytest.mark.vcan

ECHO = textwrap.dedent(
    """
    import sys
    import can
    with can.Bus(interface="socketcan", channel=sys.argv[1], fd=True) as bus:
        print("ready", flush=True)
        while True:
            message = bus.recv(timeout=10.0)
            if message is None:
                sys.exit("echo: nothing received for 10 s")
            if message.arbitration_id == 0x7FF:
                break
            bus.send(can.Message(
                arbitration_id=message.arbitration_id + 0x100,
                data=bytes(reversed(message.data)),
                is_extended_id=False,
                is_fd=message.is_fd,
                bitrate_switch=message.bitrate_switch,
            ))
    """
)


def _recv(bus: can.BusABC, timeout: float = 5.0) -> can.Message:
    message = bus.recv(timeout=timeout)
    assert message is not None, "no reply within 5 s"
    return message


def test_standard_and_fd_frames_between_two_processes(vcan0: str) -> None:
    echo = subprocess.Popen([sys.executable, "-c", ECHO, vcan0], stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout is not None
        assert echo.stdout.readline().strip() == "ready"
        with can.Bus(interface="socketcan", channel=vcan0, fd=True) as bus:
            standard = bytes(range(8))
            bus.send(can.Message(arbitration_id=0x001, data=standard, is_extended_id=False))
            reply = _recv(bus)
            assert reply.arbitration_id == 0x101
            assert not reply.is_fd
            assert not reply.is_extended_id
            assert bytes(reply.data) == bytes(reversed(standard))

            fd_payload = bytes(range(64))
            bus.send(
                can.Message(
                    arbitration_id=0x002,
                    data=fd_payload,
                    is_extended_id=False,
                    is_fd=True,
                    bitrate_switch=True,
                )
            )
            reply = _recv(bus)
            assert reply.arbitration_id == 0x102
            assert reply.is_fd
            assert reply.bitrate_switch
            assert reply.dlc == 64
            assert bytes(reply.data) == bytes(reversed(fd_payload))

            bus.send(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False))
        assert echo.wait(timeout=10) == 0
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()


def test_vcan1_is_a_separate_bus(vcan0: str, vcan1: str) -> None:
    with (
        can.Bus(interface="socketcan", channel=vcan0) as first,
        can.Bus(interface="socketcan", channel=vcan1) as second,
        can.Bus(interface="socketcan", channel=vcan1) as listener,
    ):
        first.send(can.Message(arbitration_id=0x10, data=b"\x01", is_extended_id=False))
        assert listener.recv(timeout=0.2) is None
        second.send(can.Message(arbitration_id=0x11, data=b"\x02", is_extended_id=False))
        message = listener.recv(timeout=2.0)
        assert message is not None and message.arbitration_id == 0x11
