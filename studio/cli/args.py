"""Argument groups shared by several commands (as python-can's ``can/cli.py`` shares its bus
arguments): one definition, one set of defaults (the pipeline's)."""

from __future__ import annotations

import argparse
from pathlib import Path

from shared.command_law import COMMAND_LAWS, CommandLaw
from shared.robot import bundled_robots
from studio.gaits.pipeline import DEFAULT_FORM, DEFAULT_K

_LAWS: dict[str, CommandLaw] = {law.replace("_", "-"): law for law in COMMAND_LAWS}
LAW_CHOICES = tuple(_LAWS)  # the command laws as --law spells them


def command_law(choice: str) -> CommandLaw:
    """The command law a ``--law`` choice (:data:`LAW_CHOICES`) names."""
    if choice not in _LAWS:
        raise ValueError(f"--law {choice!r}: one of {', '.join(LAW_CHOICES)}")
    return _LAWS[choice]


def robots_text() -> str:
    """The bundled robot names, for help texts."""
    return ", ".join(bundled_robots())


def add_robot(
    parser: argparse.ArgumentParser,
    *,
    default: str | None = None,
    required: bool = True,
    bundled_only: bool = False,
    note: str | None = None,
) -> None:
    """``--robot``: a bundled name or (unless ``bundled_only``) a description .toml; required
    unless ``default`` is given or ``required`` is False; ``note`` ends its help."""
    what = f"bundled name ({robots_text()})" + ("" if bundled_only else " or a .toml path")
    if default is not None:
        parser.add_argument("--robot", default=default, help=f"{what}; default {default}")
        return
    text = what if note is None else f"{what}; {note}"
    parser.add_argument("--robot", required=required, help=text)


def add_formula(parser: argparse.ArgumentParser) -> None:
    """The formula a rollout is distilled into: ``--form``, ``-k``, ``--harmonic`` /
    ``--independent`` (default: fourier, K = 4, harmonics of one fundamental)."""
    parser.add_argument(
        "--form",
        choices=("fourier", "serpentoid"),
        default=DEFAULT_FORM,
        help=f"fourier: K sines per joint (eq. 8); serpentoid: eq. 9 (default {DEFAULT_FORM})",
    )
    parser.add_argument(
        "-k", type=int, default=DEFAULT_K, help=f"sines per joint for fourier (default {DEFAULT_K})"
    )
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument(
        "--harmonic",
        dest="harmonic",
        action="store_true",
        default=True,
        help="fourier: one fundamental shared by all joints and its harmonics (the default: an "
        "exact period, so the tight proved bounds)",
    )
    kind.add_argument(
        "--independent",
        dest="harmonic",
        action="store_false",
        help="fourier: each joint's K strongest frequencies (the paper's top-K)",
    )


def add_fit(parser: argparse.ArgumentParser) -> None:
    """A rollout and how to fit it (``fit``, ``distill``)."""
    parser.add_argument("rollout", type=Path, help="rollout file (.npz) from `rollout`")
    add_formula(parser)
    parser.add_argument(
        "--signal",
        choices=("setpoint", "commanded", "position"),
        default="setpoint",
        help="what to fit: guarded set-points (default), policy commands, measured angles",
    )
    parser.add_argument(
        "--duration",
        default=None,
        help="gait duration in s, or `periodic` (default: the rollout's episode duration)",
    )
    parser.add_argument(
        "--law",
        choices=LAW_CHOICES,
        default="position",
        help="the command law its frames go under: position (v_des 0, the default) or "
        "rate-feedforward (v_des the set-point's own rate: the joints track it closer; with "
        "--signal position it commands the policy's measured motion as it ran)",
    )
    parser.add_argument("--gait-id", help="default: ROBOT-FORM[-kK[h]]")
    parser.add_argument("--out", type=Path, required=True, help="gait file to write (.json)")


def taper_values(text: str) -> tuple[float, ...]:
    """A --taper argument: comma-separated numbers (argparse type)."""
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give comma-separated numbers, one per steered bend"
        ) from None
