"""The ``unixcan`` python-can interface: frames, order, timestamps, many nodes, across processes,
bus-off when the carrier goes, clear errors.  Real Unix sockets and real processes throughout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
from can.bus import BusState

from shared.unixcan import HEADER, UnixCanBus, decode_frame, encode_frame


def _channel() -> str:
    return f"@test-{uuid.uuid4().hex}"


@pytest.fixture
def pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    channel = _channel()
    first = can.Bus(interface="unixcan", channel=channel)  # by name, through the entry point
    second = can.Bus(interface="unixcan", channel=channel)
    yield first, second
    second.shutdown()
    first.shutdown()


FRAMES = [
    can.Message(arbitration_id=0x001, data=b"\x01\x02\x03", is_extended_id=False),
    can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False),
    can.Message(arbitration_id=0x1FFFFFFF, data=b"\xff" * 8, is_extended_id=True),
    can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=6, is_extended_id=False),
    can.Message(arbitration_id=0x000, data=b"", is_extended_id=False),
    can.Message(arbitration_id=0x10, data=bytes(range(64)), is_fd=True, bitrate_switch=True),
    can.Message(arbitration_id=0x20, is_error_frame=True, data=b"\x00" * 8),
]


def _same(a: can.Message, b: can.Message) -> bool:
    return a.equals(b, timestamp_delta=None, check_channel=False, check_direction=False)


def test_the_bus_opens_by_name_and_the_first_carries_the_channel(pair) -> None:  # type: ignore[no-untyped-def]
    first, second = pair
    assert isinstance(first, UnixCanBus) and first.carrier
    assert isinstance(second, UnixCanBus) and not second.carrier
    assert first.state == second.state == BusState.ACTIVE


@pytest.mark.parametrize("frame", FRAMES, ids=lambda m: repr(m)[:40])
def test_every_kind_of_frame_arrives_as_sent_both_ways(pair, frame: can.Message) -> None:  # type: ignore[no-untyped-def]
    first, second = pair
    for sender, receiver in ((first, second), (second, first)):
        sender.send(frame)
        got = receiver.recv(timeout=1.0)
        assert got is not None and _same(got, frame), got
        assert got.is_rx and got.channel == sender.channel


def test_frames_keep_their_order_and_carry_the_time_of_sending(pair) -> None:  # type: ignore[no-untyped-def]
    first, second = pair
    before = time.time()
    for index in range(2000):
        second.send(can.Message(arbitration_id=index % 0x800, data=index.to_bytes(4, "big")))
    after = time.time()
    got = [first.recv(timeout=1.0) for _ in range(2000)]
    assert [int.from_bytes(m.data, "big") for m in got if m is not None] == list(range(2000))
    stamps = [m.timestamp for m in got if m is not None]
    assert before <= stamps[0] and stamps == sorted(stamps) and stamps[-1] <= after
    assert first.recv(timeout=0.0) is None


def test_every_node_hears_every_other_node_but_not_itself() -> None:
    channel = _channel()
    buses = [can.Bus(interface="unixcan", channel=channel) for _ in range(3)]
    try:
        for number, sender in enumerate(buses):
            sender.send(can.Message(arbitration_id=number, data=b"x"))
            for receiver in buses:
                got = receiver.recv(timeout=0.2 if receiver is not sender else 0.05)
                if receiver is sender:
                    assert got is None
                else:
                    assert got is not None and got.arbitration_id == number
    finally:
        for bus in reversed(buses):
            bus.shutdown()


def test_receive_own_messages_and_filters() -> None:
    channel = _channel()
    with (
        can.Bus(interface="unixcan", channel=channel, receive_own_messages=True) as a,
        can.Bus(
            interface="unixcan",
            channel=channel,
            can_filters=[{"can_id": 0x10, "can_mask": 0x7FF, "extended": False}],
        ) as b,
    ):
        a.send(can.Message(arbitration_id=0x11, data=b"1", is_extended_id=False))
        a.send(can.Message(arbitration_id=0x10, data=b"2", is_extended_id=False))
        own = [a.recv(timeout=0.5), a.recv(timeout=0.5)]
        assert [m.arbitration_id for m in own if m is not None] == [0x11, 0x10]
        assert all(m is not None and not m.is_rx for m in own)
        got = b.recv(timeout=0.5)
        assert got is not None and got.arbitration_id == 0x10
        assert b.recv(timeout=0.05) is None


def test_recv_waits_for_its_timeout_and_no_longer(pair) -> None:  # type: ignore[no-untyped-def]
    first, _ = pair
    start = time.monotonic()
    assert first.recv(timeout=0.05) is None
    assert 0.04 <= time.monotonic() - start < 1.0


_ECHO = """
import sys, can
bus = can.Bus(interface="unixcan", channel=sys.argv[1])
print("open", bus.carrier, flush=True)
while True:
    msg = bus.recv(timeout=10)
    if msg is None or msg.arbitration_id == 0x7FF:
        break
    bus.send(can.Message(arbitration_id=msg.arbitration_id + 1, data=msg.data,
                         is_extended_id=False))
bus.shutdown()
"""


def _echo(channel: str) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [sys.executable, "-c", _ECHO, channel], stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    assert process.stdout.readline().startswith("open")
    return process


def test_two_processes_talk_and_a_lost_carrier_is_bus_off_with_a_clear_error() -> None:
    channel = _channel()
    echo = _echo(channel)  # it opened first: it carries the channel
    bus = can.Bus(interface="unixcan", channel=channel)
    try:
        assert not bus.carrier
        for index in range(100):
            bus.send(can.Message(arbitration_id=0x100, data=bytes([index]), is_extended_id=False))
            reply = bus.recv(timeout=2.0)
            assert reply is not None and reply.arbitration_id == 0x101
            assert reply.data == bytes([index])
        os.kill(echo.pid, signal.SIGKILL)
        echo.wait()
        with pytest.raises(can.CanOperationError, match="bus off: the process carrying"):
            bus.recv(timeout=2.0)
        assert bus.state == BusState.ERROR
        with pytest.raises(can.CanOperationError, match="bus off"):
            bus.send(can.Message(arbitration_id=1, data=b"", is_extended_id=False))
    finally:
        bus.shutdown()
        if echo.poll() is None:
            echo.kill()
            echo.wait()


def test_the_carrier_outlives_a_node_that_leaves() -> None:
    channel = _channel()
    bus = can.Bus(interface="unixcan", channel=channel)  # carries it
    echo = _echo(channel)
    try:
        bus.send(can.Message(arbitration_id=0x200, data=b"a", is_extended_id=False))
        assert bus.recv(timeout=2.0) is not None
        bus.send(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False))  # leave
        echo.wait(timeout=10)
        assert bus.recv(timeout=0.1) is None  # a node leaving is not an error for the carrier
        bus.send(can.Message(arbitration_id=0x200, data=b"b", is_extended_id=False))
        assert bus.state == BusState.ACTIVE
    finally:
        bus.shutdown()


def test_a_socket_file_channel_and_a_stale_file_left_by_a_killed_carrier(tmp_path: Path) -> None:
    path = str(tmp_path / "bus.sock")
    echo = _echo(path)
    os.kill(echo.pid, signal.SIGKILL)
    echo.wait()
    assert Path(path).exists()  # nobody removed it
    with (
        can.Bus(interface="unixcan", channel=path) as a,
        can.Bus(interface="unixcan", channel=path) as b,
    ):
        assert isinstance(a, UnixCanBus) and a.carrier
        a.send(can.Message(arbitration_id=3, data=b"ok", is_extended_id=False))
        got = b.recv(timeout=1.0)
        assert got is not None and got.data == b"ok"
    assert not Path(path).exists()  # the carrier removes its socket file


def test_a_full_send_buffer_raises_instead_of_blocking_forever(pair) -> None:  # type: ignore[no-untyped-def]
    _, second = pair  # the carrier never reads
    frame = can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False)

    def fill() -> None:
        for _ in range(10_000_000):
            second.send(frame, timeout=0.01)

    start = time.monotonic()
    with pytest.raises(can.CanOperationError, match="transmit buffer full"):
        fill()
    assert time.monotonic() - start < 60


@pytest.mark.parametrize("channel", [None, "", "@", 3])
def test_a_missing_channel_is_refused(channel: object) -> None:
    with pytest.raises(can.CanInitializationError, match="unixcan needs a channel"):
        UnixCanBus(channel=channel)


def test_a_channel_in_a_missing_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(can.CanInitializationError, match="unixcan"):
        can.Bus(interface="unixcan", channel=str(tmp_path / "no" / "such" / "bus.sock"))


def test_use_after_shutdown_and_bad_packets_are_clear_errors(pair) -> None:  # type: ignore[no-untyped-def]
    first, _ = pair
    first.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        first.send(can.Message(arbitration_id=1, data=b""))
    with pytest.raises(can.CanOperationError, match="no frame"):
        decode_frame(b"\x00" * (HEADER.size - 1), "x")
    packet = encode_frame(can.Message(arbitration_id=1, data=b"abc", is_extended_id=False))
    with pytest.raises(can.CanOperationError, match="length"):
        decode_frame(packet[:-1], "x")
