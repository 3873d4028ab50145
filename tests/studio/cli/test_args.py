"""The studio's shared argument groups (studio.cli.args): one --robot, one formula's defaults."""

from __future__ import annotations

import argparse
import re

import pytest

from shared.robot import bundled_robots
from studio.cli.app import build_parser
from studio.cli.args import add_formula, add_robot
from studio.gaits.pipeline import DEFAULT_FORM, DEFAULT_K


def _parser(**options: object) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(exit_on_error=False)
    add_robot(parser, **options)  # type: ignore[arg-type]
    return parser


def _robot_help(parser: argparse.ArgumentParser) -> str:
    (action,) = [a for a in parser._actions if a.dest == "robot"]
    return action.help or ""


def test_robot_is_required_by_default_and_names_the_bundled_robots(capsys) -> None:  # type: ignore[no-untyped-def]
    parser = _parser()
    with pytest.raises(SystemExit):
        parser.parse_args([])
    assert "--robot" in capsys.readouterr().err
    assert parser.parse_args(["--robot", "seels"]).robot == "seels"
    text = _robot_help(parser)
    assert all(name in text for name in bundled_robots()) and ".toml" in text


def test_robot_default_optional_and_bundled_only_forms() -> None:
    assert _parser(default="eels").parse_args([]).robot == "eels"
    assert "default eels" in _robot_help(_parser(default="eels"))
    assert _parser(required=False).parse_args([]).robot is None
    assert ".toml" not in _robot_help(_parser(bundled_only=True))
    assert _robot_help(_parser(required=False, note="of a log")).endswith("; of a log")


def test_formula_defaults_are_the_pipelines() -> None:
    parser = argparse.ArgumentParser()
    add_formula(parser)
    args = parser.parse_args([])
    assert (args.form, args.k, args.harmonic) == (DEFAULT_FORM, DEFAULT_K, True)
    assert parser.parse_args(["--independent"]).harmonic is False


@pytest.mark.parametrize(
    "command",
    [
        "certify",
        "distill",
        "tune",
        "search",
        "sweep",
        "mjcf",
        "rollout",
        "steer",
        "train",
        "view",
        "demo",
    ],
)
def test_every_command_with_a_robot_takes_it_from_the_one_helper(command: str) -> None:
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    text = _robot_help(sub)
    names = re.escape(", ".join(bundled_robots()))
    assert re.fullmatch(rf"bundled name \({names}\)( or a \.toml path)?(; .+)?", text), text
