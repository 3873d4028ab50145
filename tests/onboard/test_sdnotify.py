from __future__ import annotations

import configparser
import socket
from pathlib import Path

from onboard.sdnotify import Notifier

UNIT = Path(__file__).resolve().parents[2] / "onboard" / "systemd" / "snakegait-onboard.service"


def test_datagrams_reach_the_notify_socket(tmp_path: Path) -> None:
    path = tmp_path / "notify"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(str(path))
    server.settimeout(2.0)
    notifier = Notifier(str(path))
    assert notifier.enabled
    for state in ("READY=1", "WATCHDOG=1", "STOPPING=1"):
        assert notifier.notify(state)
        assert server.recv(256).decode() == state
    notifier.close()
    server.close()


def test_abstract_socket_names(tmp_path: Path) -> None:
    server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    server.bind(b"\0snakegait-test-" + tmp_path.name.encode())
    server.settimeout(2.0)
    notifier = Notifier("@snakegait-test-" + tmp_path.name)
    assert notifier.notify("READY=1")
    assert server.recv(64) == b"READY=1"
    server.close()


def test_outside_systemd_it_is_a_no_op(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    notifier = Notifier()
    assert not notifier.enabled
    assert not notifier.notify("READY=1")


def test_unit_file_is_hardened_and_does_not_loop_on_faults() -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read_string(UNIT.read_text().replace("\\\n", " "))
    service = unit["Service"]
    assert service["Type"] == "notify"
    assert service["WatchdogSec"]
    assert service["NoNewPrivileges"] == "yes"
    assert service["ProtectSystem"] == "strict"
    assert service["ProtectHome"] == "yes"
    assert service["User"] == "snakegait"
    assert set(service["RestartPreventExitStatus"].split()) == {"1", "2"}
    assert service["Restart"] == "on-abnormal"
