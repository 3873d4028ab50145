"""Every command example in the README parses against the real command lines, and the cheap ones
run: the README's examples cannot drift from the code unnoticed.

The examples that do real work (train, demo, distill ...) are parsed, not run here; the demo and
the whole pipeline run in their own tests and in CI (`make demo`).
"""

from __future__ import annotations

import argparse
import re
import shlex
from collections.abc import Callable
from pathlib import Path

import pytest

from firmware_sim.cli import build_parser as fwsim_parser
from onboard.cli import build_parser as onboard_parser
from onboard.cli import main as onboard_main
from studio.cli.app import build_parser as studio_parser
from studio.cli.app import main as studio_main

README = Path(__file__).resolve().parents[1] / "README.md"
PARSERS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "snakegait-studio": studio_parser,
    "snakegait-onboard": onboard_parser,
    "snakegait-fwsim": fwsim_parser,
}


def _examples() -> list[str]:
    """The command lines of the README's ``sh`` blocks (continuations joined, comments cut)."""
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.S)
    lines: list[str] = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            command = line.split("  #")[0].strip()
            if command.split(" ", 1)[0] in PARSERS:
                lines.append(command)
    return lines


def _argv(example: str) -> list[str]:
    """One concrete argv of an example: ``[opt]`` kept, of ``[a | b]`` and ``A|B`` the first,
    an upper-case metavariable (``S``, ``N``, ``DIR``) given the value 1."""
    text = re.sub(r"\[([^\[\]]*?)\s\|\s[^\[\]]*\]", r"[\1]", example)
    text = text.replace("[", " ").replace("]", " ")
    text = re.sub(r"(\S+)\|\S+", r"\1", text)
    return [("1" if re.fullmatch(r"[A-Z][A-Z0-9_]*", w) else w) for w in shlex.split(text)]


EXAMPLES = _examples()


def test_the_readme_has_examples_of_every_command_line() -> None:
    assert {e.split()[0] for e in EXAMPLES} == set(PARSERS)
    assert len(EXAMPLES) >= 15


@pytest.mark.parametrize("example", EXAMPLES)
def test_each_readme_example_parses(example: str) -> None:
    program, *argv = _argv(example)
    if argv == ["--help"]:
        return  # run below
    parser = PARSERS[program]()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse refused it: the README is wrong
        pytest.fail(f"{example!r}: {program} refuses it (exit {exc.code})")
    if program != "snakegait-fwsim":  # the one without subcommands
        assert getattr(args, "command", None), example


def test_the_cheap_readme_examples_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert "snakegait-studio robot eels" in EXAMPLES
    assert studio_main(["robot", "eels"]) == 0
    assert "twist_00" in capsys.readouterr().out
    assert studio_main(["mjcf", "--robot", "eels", "--check"]) == 0
    assert "MuJoCo" in capsys.readouterr().out
    assert onboard_main(["robot", "eels"]) == 0
    assert "bend_09" in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:
        studio_main(["--help"])
    assert done.value.code == 0
    listed = capsys.readouterr().out
    for example in EXAMPLES:  # every studio command the README shows is in the help's list
        program, *argv = _argv(example)
        if program == "snakegait-studio" and argv and not argv[0].startswith("-"):
            assert re.search(rf"^    {re.escape(argv[0])}\s", listed, flags=re.M), argv[0]
