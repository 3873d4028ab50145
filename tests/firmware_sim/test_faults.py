"""Each fault kind is observable on the bus exactly as configured."""

from __future__ import annotations

import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_sim.bus import FirmwareSim
from firmware_sim.faults import FaultInjector, FaultsFileError, load_faults, parse_faults
from firmware_sim.monitor import BusMonitor
from firmware_sim.plants import IdealPlant
from shared.mit import ENTER_MOTOR_MODE, MitRanges, encode_commands
from shared.robot import load_robot

ROBOT = load_robot("seels")
RANGES = MitRanges.for_robot(ROBOT)


class Rig:
    """A scripted host, the simulated firmware with faults, and a monitor on the host side."""

    def __init__(self, faults_toml: str) -> None:
        channel = f"faults-{uuid.uuid4()}"
        self.host = can.Bus(interface="virtual", channel=channel)
        self.firmware_bus = can.Bus(interface="virtual", channel=channel)
        self.injector = FaultInjector(parse_faults(faults_toml))
        self.sim = FirmwareSim(ROBOT, self.firmware_bus, IdealPlant(ROBOT), faults=self.injector)
        self.monitor = BusMonitor(ROBOT)
        self.sent = 0

    def close(self) -> None:
        self.host.shutdown()
        self.firmware_bus.shutdown()

    def drain(self) -> list[can.Message]:
        out = []
        while (message := self.host.recv(timeout=0.0)) is not None:
            self.monitor.on_message_received(message)
            out.append(message)
        return out

    def enable(self) -> None:
        for can_id in ROBOT.can_ids():
            self.host.send(
                can.Message(arbitration_id=can_id, data=ENTER_MOTOR_MODE, is_extended_id=False)
            )
        self.sim.advance(0.01)
        self.drain()

    def command_cycles(self, cycles: int, target: float = 0.3) -> list[list[can.Message]]:
        per_cycle = []
        frames = encode_commands(target, 0.0, ROBOT.control.kp, ROBOT.control.kd, 0.0, RANGES)
        for _ in range(cycles):
            for can_id, frame in zip(ROBOT.can_ids(), frames, strict=True):
                self.host.send(
                    can.Message(arbitration_id=can_id, data=frame.tobytes(), is_extended_id=False)
                )
                self.sent += 1
            self.sim.advance(0.01)
            per_cycle.append(self.drain())
        return per_cycle


@pytest.fixture
def rig_factory():  # type: ignore[no-untyped-def]
    rigs: list[Rig] = []

    def make(text: str) -> Rig:
        rigs.append(Rig(text))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


def _replies_from(cycles: list[list[can.Message]], can_id: int) -> int:
    return sum(1 for cycle in cycles for m in cycle if m.data[0] == can_id)


def test_drop_replies_exactly_as_counted_and_reproducible(rig_factory) -> None:  # type: ignore[no-untyped-def]
    text = 'seed = 5\n[[fault]]\nkind = "drop_replies"\nnodes = [3]\nfraction = 0.25\n'
    counts = []
    for _ in range(2):
        rig = rig_factory(text)
        rig.enable()
        cycles = rig.command_cycles(200)
        dropped = rig.injector.counts["drop_replies"]
        assert _replies_from(cycles, 3) == 200 - dropped
        assert _replies_from(cycles, 4) == 200  # other nodes untouched
        counts.append(dropped)
    assert counts[0] == counts[1]  # same seed, same faults
    assert 30 <= counts[0] <= 70  # about a quarter of 200


def test_delay_replies(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory('[[fault]]\nkind = "delay_replies"\ndistribution = "fixed"\nvalue = 0.004\n')
    rig.enable()
    frame = encode_commands(0.0, 0.0, 0.0, 0.0, 0.0, RANGES)[0].tobytes()
    rig.host.send(can.Message(arbitration_id=1, data=frame, is_extended_id=False))
    rig.sim.advance(0.003)
    assert rig.drain() == []
    rig.sim.advance(0.003)
    assert len(rig.drain()) == 1


def test_dead_node_stops_replying_and_driving(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory('[[fault]]\nkind = "dead"\nnodes = [2]\nafter = 0.5\n')
    rig.enable()
    cycles = rig.command_cycles(100)  # 1 s
    alive = _replies_from(cycles[:45], 2)
    assert alive == 45
    assert _replies_from(cycles[55:], 2) == 0
    assert rig.sim.torque[1] == 0.0


@pytest.mark.parametrize("mode", ["encoder", "locked"])
def test_stuck_joint(rig_factory, mode: str) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(f'[[fault]]\nkind = "stuck"\nnodes = [1]\nmode = "{mode}"\nafter = 0.0\n')
    rig.enable()
    rig.command_cycles(50, target=0.5)
    replies = [r for r in rig.monitor.records if r.kind == "reply" and r.joint == "pitch_00"]
    if mode == "encoder":
        assert replies[-1].fields["p"] == pytest.approx(0.0, abs=1e-3)  # reads frozen
        assert rig.sim.plant.position[0] > 0.1  # while the joint moves (it winds up)
    else:
        assert rig.sim.plant.position[0] == 0.0  # held in place
    assert rig.sim.plant.position[2] == pytest.approx(0.5, abs=0.02)  # others track


def test_wrong_id_and_corrupt_payload(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory(
        'seed = 1\n[[fault]]\nkind = "wrong_id"\nnodes = [5]\nfraction = 1.0\nreply_id = 99\n'
        '[[fault]]\nkind = "corrupt"\nnodes = [6]\nfraction = 1.0\nbyte = 2\n'
    )
    rig.enable()
    clean = Rig("")
    try:
        clean.enable()
        faulty_cycles = rig.command_cycles(10)
        clean_cycles = clean.command_cycles(10)
    finally:
        clean.close()
    assert _replies_from(faulty_cycles, 99) == 10
    assert _replies_from(faulty_cycles, 5) == 0
    # ID 99 is no actuator of this robot: the enable reply and the 10 command replies
    assert rig.monitor.count("malformed") == 11
    corrupt = [bytes(m.data) for c in faulty_cycles for m in c if m.data[0] == 6]
    honest = [bytes(m.data) for c in clean_cycles for m in c if m.data[0] == 6]
    assert len(corrupt) == len(honest) == 10
    assert all(a[2] == b[2] ^ 0xFF and a[:2] == b[:2] for a, b in zip(corrupt, honest, strict=True))


def test_bus_off_interval(rig_factory) -> None:  # type: ignore[no-untyped-def]
    rig = rig_factory('[[fault]]\nkind = "bus_off"\nstart = 0.2\nduration = 0.3\n')
    rig.enable()
    cycles = rig.command_cycles(80)
    heard = [len(c) for c in cycles]
    assert all(n == 20 for n in heard[:19])
    assert all(n == 0 for n in heard[21:49])
    assert all(n == 20 for n in heard[51:])
    assert rig.sim.counters.lost_to_bus_off > 0


def test_bad_faults_files_say_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(FaultsFileError, match=r"fault\.0\.drop_replies\.fraction"):
        parse_faults('[[fault]]\nkind = "drop_replies"\nfraction = 1.5\n', "f.toml")
    with pytest.raises(FaultsFileError, match=r"fault\.0"):
        parse_faults('[[fault]]\nkind = "meteor"\n')
    with pytest.raises(FaultsFileError, match="not valid TOML"):
        parse_faults("[[fault")
    with pytest.raises(FaultsFileError, match="cannot read"):
        load_faults(tmp_path / "missing.toml")
    assert np.isclose(parse_faults("seed = 3").seed, 3)
