from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from studio.cli.app import main

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    ("script", "module"),
    [("snakegait-studio", "studio"), ("snakegait-fwsim", "firmware_sim")],
)
def test_help_works_from_console_script_and_module(script: str, module: str) -> None:
    for argv in ([str(BIN / script), "--help"], [sys.executable, "-m", module, "--help"]):
        result = subprocess.run(argv, capture_output=True, text=True, check=False)
        assert result.returncode == 0, result.stderr
        assert f"usage: {script}" in result.stdout


def test_mjcf_check_loads_with_mujoco(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mjcf", "--robot", "seels", "--check"]) == 0
    out = capsys.readouterr().out
    assert "20 position actuators" in out


def test_mjcf_prints_xml(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mjcf", "--robot", "eels", "--actuator", "motor"]) == 0
    assert capsys.readouterr().out.startswith('<mujoco model="eels">')


def test_version() -> None:
    result = subprocess.run(
        [str(BIN / "snakegait-studio"), "--version"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0
    assert result.stdout.startswith("snakegait-studio ")


def test_the_studio_refuses_a_node_id_over_one_byte_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from shared.robot import ROBOTS_DIR  # noqa: PLC0415

    path = tmp_path / "wide.toml"
    path.write_text(
        (ROBOTS_DIR / "eels.toml").read_text().replace("can_id = 2\n", "can_id = 300\n", 1)
    )
    assert main(["robot", str(path)]) == 2
    err = capsys.readouterr().err
    assert "CAN ID 300" in err and "one byte" in err and err.count("\n") == 1


def test_handmade_rollout_and_demo_start_without_torch() -> None:
    """`rollout handmade` and the demo's modules import no learning library (torch takes ~2 s
    to import); only loading a policy .zip does."""
    code = (
        "import sys, studio.cli.rollout, studio.demo, studio.task.scripted\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
