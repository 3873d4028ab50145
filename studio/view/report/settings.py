"""The report's configuration: which robots and gaits it compares (:data:`DEFAULT_CASES`, read
from ``cases.toml`` beside this module), its settings and their quick form (:data:`QUICK`)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studio.artefacts import STUDIO, ZOO, ZOO_GAITS
from studio.errors import ConfigError
from studio.gaits.robustness import STANDARD_VARIANTS
from studio.sim.physics import ModelVariant

FloatArray = npt.NDArray[np.float64]


# The paper's own figures (EELS, 600 steps), quoted beside ours; nothing here re-measures them.
PAPER_EELS = {"RL + FFT (K = 75)": 3.8, "RL + LSR": 2.5}
CASES_FILE = STUDIO / "view" / "report" / "cases.toml"  # package data


@dataclass(frozen=True)
class RobotCase:
    """What the report compares on one robot: its committed policy and committed gaits."""

    robot: str
    policy: str  # zoo entry whose policy.zip is the RL row
    gaits: tuple[tuple[str, Path], ...]  # (row label, gait file)
    # ACF runs, each the keyframe cycles it fits (1: the method as published; more: the warm
    # start carried on, where a bend-twist chain's twists reach their stops); () for none.
    acf_cycles: tuple[int, ...] = (1,)


def load_cases(path: Path = CASES_FILE) -> tuple[RobotCase, ...]:
    """The ``[[robots]]`` of a cases file (``cases.toml`` beside this module is the report's
    own): a relative gait file is in the zoo's gaits folder.  Raises ConfigError on a file that
    is not TOML, unknown keys, a policy that is not in the zoo and a gait file that is not
    there, naming it."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not a report cases file: {exc}") from exc
    cases = []
    for entry in data.get("robots", []):
        unknown = sorted(set(entry) - {"robot", "policy", "gaits", "acf_cycles"})
        if unknown or not {"robot", "policy"} <= set(entry):
            raise ConfigError(
                f"{path}: a [[robots]] entry has robot, policy, gaits and acf_cycles"
                + (f", not {', '.join(unknown)}" if unknown else "")
            )
        if not (ZOO / entry["policy"] / "policy.zip").is_file():
            raise ConfigError(f"{path}: no policy zoo/{entry['policy']}/policy.zip")
        gaits = []
        for pair in entry.get("gaits", []):
            if not (isinstance(pair, list) and len(pair) == 2):
                raise ConfigError(f"{path}: {entry['robot']}: a gait is [label, file], got {pair}")
            gait = ZOO_GAITS / pair[1]  # an absolute file stays as it is
            if not gait.is_file():
                raise ConfigError(f"{path}: {entry['robot']}: no gait file {gait}")
            gaits.append((str(pair[0]), gait))
        cycles = tuple(int(c) for c in entry.get("acf_cycles", (1,)))
        cases.append(RobotCase(entry["robot"], entry["policy"], tuple(gaits), cycles))
    if not cases:
        raise ConfigError(f"{path}: no [[robots]] to report on")
    return tuple(cases)


DEFAULT_CASES = load_cases()


@dataclass(frozen=True)
class ReportSettings:
    cases: tuple[RobotCase, ...] = DEFAULT_CASES
    steps: int = 600  # policy steps of the RL rollout
    harmonic: int = 4  # the chosen harmonic K (the paper-formulation evaluation's)
    independent: int = 8  # the chosen independent top-K
    harmonic_ks: tuple[int, ...] = tuple(range(1, 17))
    independent_ks: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 75)
    variants: tuple[ModelVariant, ...] = STANDARD_VARIANTS
    acf_keyframes: int = 16
    workers: int = 2
    # Ray instead of local processes (studio.sim.cluster): "local" or a cluster's head address.
    address: str | None = None

    def __post_init__(self) -> None:
        if self.steps < 2 or self.workers < 1 or self.acf_keyframes < 3:
            raise ConfigError("steps ≥ 2, workers ≥ 1 and acf_keyframes ≥ 3, please")
        if not self.cases:
            raise ConfigError("no robots to report on")


# A configuration small enough for a test: every section, every figure, in about a minute.
QUICK = ReportSettings(
    steps=80,
    harmonic_ks=(1, 2),
    independent_ks=(2,),
    variants=(STANDARD_VARIANTS[0], STANDARD_VARIANTS[1]),
    acf_keyframes=6,
)
