"""CAN transports without kernel CAN, side by side: one executor-like cycle's round trip.

    .venv/bin/python benchmarks/can_transports.py [--cycles 500] [--rounds 3] [--load]

Each cycle sends one command frame to each of 20 nodes and waits for the 20 replies, at 100 Hz
(the executor's pattern); a peer echoes every frame.  Transports:

- ``unixcan``: this project's python-can interface over a Unix socket, the peer in its own
  process (what the demo uses when there is no vcan);
- ``udp_multicast``: python-can's, the peer in its own process, inside a private network
  namespace whose only interface is loopback (the benchmark re-runs itself under
  ``unshare -n``; needs root and python-can's ``msgpack`` extra, else the row says why);
- ``virtual``: python-can's in-process bus, the peer in a thread of this process (one GIL, as
  the demo did before).

Rounds alternate the transports, so the VM's drifting speed weighs on each alike.  Prints the
round trip's p50 / p99 / max (ms), the cycles that lost a reply (none came within 50 ms), and a
one-way burst's frames per second.  ``--load`` adds a busy loop pinned to the last core.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import threading
import time
import uuid

import can
import numpy as np

NODES = 20
PEER = """
import sys, can
bus = can.Bus(interface=sys.argv[1], channel=sys.argv[2])
print("ready", flush=True)
while True:
    msg = bus.recv(timeout=5)
    if msg is None or msg.arbitration_id == 0x7FF:
        break
    if msg.arbitration_id == 0x7FE:
        continue  # burst frames: counted by nobody, answered by nobody
    bus.send(can.Message(arbitration_id=0, data=bytes([msg.arbitration_id]) + bytes(5),
                         is_extended_id=False))
bus.shutdown()
"""


def _peer_thread(interface: str, channel: str) -> threading.Thread:
    ready = threading.Event()

    def run() -> None:
        bus = can.Bus(interface=interface, channel=channel)
        ready.set()
        while True:
            msg = bus.recv(timeout=5)
            if msg is None or msg.arbitration_id == 0x7FF:
                break
            if msg.arbitration_id == 0x7FE:
                continue
            reply = bytes([msg.arbitration_id]) + bytes(5)
            bus.send(can.Message(arbitration_id=0, data=reply, is_extended_id=False))
        bus.shutdown()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    ready.wait(5)
    return thread


def _peer_process(interface: str, channel: str) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [sys.executable, "-c", PEER, interface, channel], stdout=subprocess.PIPE, text=True
    )
    if process.stdout is None or not process.stdout.readline().startswith("ready"):
        raise RuntimeError(f"the {interface} peer did not start")
    return process


def _cycles(bus: can.BusABC, messages: list[can.Message], cycles: int) -> tuple[list[float], int]:
    """``cycles`` 100 Hz cycles: every node's frame out, then its reply back (50 ms at most)."""
    trips, lost = [], 0
    next_cycle = time.monotonic()
    for _ in range(cycles):
        start = time.monotonic()
        for message in messages:
            bus.send(message)
        heard = 0
        while heard < NODES:
            reply = bus.recv(timeout=max(0.0, start + 0.05 - time.monotonic()))
            if reply is None:
                lost += 1
                break
            heard += 1
        trips.append(time.monotonic() - start)
        next_cycle += 0.01
        time.sleep(max(0.0, next_cycle - time.monotonic()))
    while bus.recv(timeout=0.1) is not None:  # late replies of lost cycles
        pass
    return trips, lost


def _burst(bus: can.BusABC) -> float:
    """Frames per second of 20,000 frames sent back to back (nobody answers them)."""
    burst = can.Message(arbitration_id=0x7FE, data=bytes(8), is_extended_id=False)
    start = time.monotonic()
    for _ in range(20_000):
        bus.send(burst)
    return 20_000 / (time.monotonic() - start)


def measure(interface: str, cycles: int) -> dict[str, float]:
    channel = {
        "unixcan": f"@bench-{uuid.uuid4().hex}",
        "udp_multicast": "239.74.163.2",
        "virtual": f"bench-{uuid.uuid4()}",
    }[interface]
    process, peer = None, None
    if interface == "virtual":
        bus = can.Bus(interface=interface, channel=channel)
        peer = _peer_thread(interface, channel)
    else:
        if interface == "udp_multicast":  # no carrier: any order
            bus = can.Bus(interface=interface, channel=channel)
        process = _peer_process(interface, channel)
        if interface == "unixcan":  # the peer carries the channel, as firmware_sim does
            bus = can.Bus(interface=interface, channel=channel)
    messages = [
        can.Message(arbitration_id=node + 1, data=bytes(8), is_extended_id=False)
        for node in range(NODES)
    ]
    try:
        trips, lost = _cycles(bus, messages, cycles)
        rate = _burst(bus)
        time.sleep(0.5)  # let the peer drain the burst
        for _ in range(10):  # a datagram may be dropped: say stop more than once
            try:
                bus.send(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False))
            except can.CanOperationError:
                break  # unixcan: the peer carried the channel and has stopped (bus-off)
            time.sleep(0.01)
    finally:
        if process is not None:
            process.wait(timeout=30)
        if peer is not None:
            peer.join(timeout=30)
        bus.shutdown()
    ms = np.array(trips) * 1000
    return {
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
        "lost": lost,
        "rate": rate,
    }


def _in_private_netns() -> bool:
    """Re-run under ``unshare -n`` with only loopback up (multicast on it); False if we can't."""
    if os.environ.get("SNAKEGAIT_BENCH_NETNS") == "1":
        return False
    if os.geteuid() != 0 or shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    script = (
        "ip link set lo up && ip link set lo multicast on && "
        'ip route add 224.0.0.0/4 dev lo && exec "$@"'
    )
    env = dict(os.environ, SNAKEGAIT_BENCH_NETNS="1")
    code = subprocess.call(
        ["unshare", "-n", "sh", "-c", script, "sh", sys.executable, *sys.argv], env=env
    )
    sys.exit(code)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=500, help="100 Hz cycles per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--load", action="store_true", help="busy loop pinned to the last core")
    parser.add_argument(
        "--udp",
        action="store_true",
        help="also udp_multicast (its round trips stalled here: see docs/transports.md)",
    )
    args = parser.parse_args()
    _in_private_netns()
    transports = ["unixcan", "udp_multicast", "virtual"] if args.udp else ["unixcan", "virtual"]
    why_not: dict[str, str] = {}
    if os.environ.get("SNAKEGAIT_BENCH_NETNS") != "1":
        why_not["udp_multicast"] = "not run: needs root and unshare for a private network namespace"
    else:
        try:
            import msgpack  # noqa: F401, PLC0415
        except ImportError:
            why_not["udp_multicast"] = "not run: python-can's udp_multicast needs msgpack"
    load = None
    if args.load:
        core = sorted(os.sched_getaffinity(0))[-1]
        busy = f"import os\nos.sched_setaffinity(0, {{{core}}})\nwhile True:\n    pass\n"
        load = subprocess.Popen([sys.executable, "-c", busy])
    results: dict[str, list[dict[str, float]]] = {t: [] for t in transports}
    try:
        for _ in range(args.rounds):
            for transport in transports:
                if transport not in why_not:
                    results[transport].append(measure(transport, args.cycles))
                    print(f"  {transport}: round done", file=sys.stderr, flush=True)
    finally:
        if load is not None:
            load.kill()
            load.wait()
    print(
        f"{NODES} frames out, {NODES} replies back, {args.cycles} cycles at 100 Hz × "
        f"{args.rounds} rounds{' (loaded)' if load else ''}; round trip in ms"
    )
    print(
        f"{'transport':<15} {'p50':>7} {'p99':>7} {'max':>7} {'lost cycles':>11} {'burst f/s':>10}"
    )
    for transport in transports:
        if transport in why_not:
            print(f"{transport:<15} {why_not[transport]}")
            continue
        rows = results[transport]
        p50 = np.median([r["p50"] for r in rows])
        p99 = np.median([r["p99"] for r in rows])
        worst = max(r["max"] for r in rows)
        lost = sum(int(r["lost"]) for r in rows)
        rate = np.median([r["rate"] for r in rows])
        print(f"{transport:<15} {p50:>7.3f} {p99:>7.3f} {worst:>7.2f} {lost:>11d} {rate:>10.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
