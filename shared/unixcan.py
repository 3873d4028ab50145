"""``unixcan``: a CAN bus between processes of one machine, over a Unix-domain socket.

A python-can interface (registered through the ``can.interface`` entry point), for machines whose
kernel has no SocketCAN: ``can.Bus(interface="unixcan", channel="@name")`` on both sides, and
going to real CAN is only ``--interface socketcan --channel can0``.  python-can's ``virtual``
bus joins buses of *one* interpreter only, so firmware_sim would share the executor's GIL; a
real actuator never shares the executor's CPU.

The channel is a socket address: ``@name`` in Linux's abstract namespace (nothing on disk,
gone with its last user), or a filesystem path.  The first bus to open a channel *carries* it
(binds, listens, relays every frame between all the others); later ones connect to it.  Every
frame sent reaches every other bus on the channel, in order, with the sender's wall-clock time
as its timestamp (as a vcan receive timestamp is the time of the send).  ``SOCK_SEQPACKET``
keeps frame boundaries and order, and a peer that goes away is seen at once: a bus whose
carrier has gone is *bus-off* (:attr:`state` is ``ERROR``; ``send`` and ``recv`` raise
:class:`can.CanOperationError` saying so), as a CAN controller left alone on its wire.  When
the socket's send buffer is full, ``send`` waits up to its timeout and then raises, as
SocketCAN's ENOBUFS does.  Frames: classic and FD, standard and extended IDs, remote and error
flags.  Why this transport rather than ``udp_multicast`` in a private network namespace:
``benchmarks/can_transports.py`` and docs/transports.md.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import stat
import struct
import time
from collections import deque
from typing import Any

import can
from can.bus import BusState

INTERFACE = "unixcan"
HEADER = struct.Struct("<dIBB")  # wall time (s), arbitration id, flags, data length
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = (1 << bit for bit in range(6))
SEND_TIMEOUT = 0.1  # s a send waits for buffer room when the caller gives no timeout
BUFFER_BYTES = 4 * 1024 * 1024  # asked of the kernel for each socket (it caps at wmem_max)


def encode_frame(msg: can.Message) -> bytes:
    """The bytes of one frame on the socket (header + data), stamped with the time of now."""
    flags = (
        (_EXTENDED if msg.is_extended_id else 0)
        | (_REMOTE if msg.is_remote_frame else 0)
        | (_ERROR if msg.is_error_frame else 0)
        | (_FD if msg.is_fd else 0)
        | (_BRS if msg.bitrate_switch else 0)
        | (_ESI if msg.error_state_indicator else 0)
    )
    data = b"" if msg.is_remote_frame else bytes(msg.data)
    length = msg.dlc if msg.is_remote_frame else len(data)
    return HEADER.pack(time.time(), msg.arbitration_id, flags, length) + data


def decode_frame(packet: bytes, channel: str) -> can.Message:
    """A received packet as a :class:`can.Message`; raises :class:`can.CanOperationError` on a
    packet that is not a frame."""
    if len(packet) < HEADER.size:
        raise can.CanOperationError(f"unixcan {channel}: a {len(packet)}-byte packet is no frame")
    stamp, arbitration_id, flags, length = HEADER.unpack_from(packet)
    data = packet[HEADER.size :]
    remote = bool(flags & _REMOTE)
    if (not remote and length != len(data)) or (remote and data):
        raise can.CanOperationError(f"unixcan {channel}: frame length {length} ≠ data {len(data)}")
    return can.Message(
        timestamp=stamp,
        arbitration_id=arbitration_id,
        is_extended_id=bool(flags & _EXTENDED),
        is_remote_frame=remote,
        is_error_frame=bool(flags & _ERROR),
        is_fd=bool(flags & _FD),
        bitrate_switch=bool(flags & _BRS),
        error_state_indicator=bool(flags & _ESI),
        dlc=length,
        data=None if remote else data,
        channel=channel,
        is_rx=True,
    )


def _address(channel: str) -> str | bytes:
    if channel.startswith("@"):
        return b"\0" + channel[1:].encode()
    return channel


def _sized(sock: socket.socket) -> socket.socket:
    for option, size in ((socket.SO_SNDBUF, BUFFER_BYTES), (socket.SO_RCVBUF, BUFFER_BYTES)):
        with contextlib.suppress(OSError):  # else the kernel's default: smaller, still correct
            sock.setsockopt(socket.SOL_SOCKET, option, size)
    sock.setblocking(False)
    return sock


class UnixCanBus(can.BusABC):
    """One node's connection to a ``unixcan`` channel (see the module docstring)."""

    def __init__(
        self,
        channel: Any = None,
        can_filters: Any = None,
        receive_own_messages: bool = False,
        **kwargs: object,
    ) -> None:
        if not isinstance(channel, str) or channel in ("", "@"):
            raise can.CanInitializationError(
                "unixcan needs a channel: '@name' (abstract socket) or a socket file path"
            )
        self.channel = channel
        self.channel_info = f"unixcan {channel}"
        self.receive_own_messages = receive_own_messages
        self._listener: socket.socket | None = None
        self._peers: list[socket.socket] = []
        self._inbox: deque[can.Message] = deque()
        self._bus_off: str | None = None
        self._open()
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    # --- opening ---------------------------------------------------------------------------

    def _open(self) -> None:
        address = _address(self.channel)
        for _ in range(20):  # another process may be taking the channel at the same instant
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            try:
                sock.connect(address)
            except (FileNotFoundError, ConnectionRefusedError) as exc:
                sock.close()
                if isinstance(exc, ConnectionRefusedError) and isinstance(address, str):
                    self._remove_stale(address)
                if self._try_carry(address):
                    return
                time.sleep(0.005)
                continue
            except OSError as exc:
                sock.close()
                raise can.CanInitializationError(f"unixcan {self.channel}: {exc}") from exc
            self._peers.append(_sized(sock))
            return
        raise can.CanInitializationError(f"unixcan {self.channel}: could not connect nor carry it")

    @staticmethod
    def _remove_stale(path: str) -> None:
        """A socket file nobody listens on is left from a process that died: remove it."""
        try:
            if stat.S_ISSOCK(os.lstat(path).st_mode):
                os.unlink(path)
        except FileNotFoundError:
            pass

    def _try_carry(self, address: str | bytes) -> bool:
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            listener.bind(address)
        except OSError as exc:
            listener.close()
            if exc.errno == errno.EADDRINUSE:
                return False  # someone else carries it now: connect to them
            raise can.CanInitializationError(f"unixcan {self.channel}: {exc}") from exc
        listener.listen(16)
        listener.setblocking(False)
        self._listener = listener
        return True

    @property
    def carrier(self) -> bool:
        """Whether this bus carries the channel (opened it first)."""
        return self._listener is not None

    # --- state -----------------------------------------------------------------------------

    @property
    def state(self) -> BusState:
        return BusState.ERROR if self._bus_off else BusState.ACTIVE

    @state.setter
    def state(self, new_state: BusState) -> None:
        raise NotImplementedError("unixcan's state follows its peers")

    def _check(self) -> None:
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info} is shut down")
        if self._bus_off:
            raise can.CanOperationError(self._bus_off)

    def _lost(self, peer: socket.socket) -> None:
        self._peers.remove(peer)
        peer.close()
        if not self.carrier:
            self._bus_off = (
                f"{self.channel_info}: bus off: the process carrying the channel has gone"
            )

    # --- receiving -------------------------------------------------------------------------

    def fileno(self) -> int:
        if self._listener is not None:
            return self._listener.fileno()
        if not self._peers:
            raise can.CanOperationError(self._bus_off or f"{self.channel_info} is shut down")
        return self._peers[0].fileno()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if self._inbox:
                return self._inbox.popleft(), False
            self._check()
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            waiting = self._peers + ([self._listener] if self._listener is not None else [])
            try:
                readable, _, _ = select.select(waiting, [], [], left)
            except InterruptedError:
                readable = []
            for sock in readable:
                if sock is self._listener:
                    self._accept()
                else:
                    self._read(sock)
            if not self._inbox and (deadline is not None and time.monotonic() >= deadline):
                self._check()
                return None, False

    def _accept(self) -> None:
        listener = self._listener
        if listener is None:
            return
        while True:
            try:
                peer, _ = listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            self._peers.append(_sized(peer))

    def _read(self, peer: socket.socket) -> None:
        while True:
            try:
                packet = peer.recv(HEADER.size + 64)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionError:
                packet = b""
            if not packet:  # the peer closed its end
                self._lost(peer)
                return
            msg = decode_frame(packet, self.channel)
            if self.carrier:  # relay to every other node on the channel
                self._write(packet, exclude=peer)
            self._inbox.append(msg)

    # --- sending ---------------------------------------------------------------------------

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` to every other bus on the channel; raises :class:`can.CanOperationError`
        when bus-off or when the send buffer stays full for ``timeout`` s (default 0.1 s)."""
        self._check()
        if not (msg.is_extended_id or msg.arbitration_id <= 0x7FF):
            raise ValueError(f"standard id {msg.arbitration_id:#x} > 0x7FF")
        packet = encode_frame(msg)
        if self._listener is not None:
            self._accept()
        self._write(packet, timeout=SEND_TIMEOUT if timeout is None else timeout)
        if self.receive_own_messages:
            own = decode_frame(packet, self.channel)
            own.is_rx = False
            self._inbox.append(own)

    def _write(
        self, packet: bytes, exclude: socket.socket | None = None, timeout: float = SEND_TIMEOUT
    ) -> None:
        for peer in list(self._peers):
            if peer is exclude:
                continue
            deadline = time.monotonic() + timeout
            while True:
                try:
                    peer.send(packet)
                    break
                except (BlockingIOError, InterruptedError):
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise can.CanOperationError(
                            f"{self.channel_info}: transmit buffer full for {timeout} s "
                            "(the other nodes are not reading)",
                            errno.ENOBUFS,
                        ) from None
                    select.select([], [peer], [], left)
                except ConnectionError:
                    self._lost(peer)
                    self._check()
                    break

    # --- closing ---------------------------------------------------------------------------

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        for peer in self._peers:
            peer.close()
        self._peers.clear()
        if self._listener is not None:
            self._listener.close()
            self._listener = None
            address = _address(self.channel)
            if isinstance(address, str):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(address)
        super().shutdown()
