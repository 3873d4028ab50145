"""The report's configuration: which robots and gaits it compares (:data:`DEFAULT_CASES`),
its settings and their quick form (:data:`QUICK`), where the committed artefacts are."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studio.errors import ConfigError
from studio.gaits.robustness import STANDARD_VARIANTS
from studio.sim.physics import ModelVariant

FloatArray = npt.NDArray[np.float64]


PROJECT_ROOT = Path(__file__).resolve().parents[3]
ZOO = PROJECT_ROOT / "studio" / "zoo"

# The paper's own figures (EELS, 600 steps), quoted beside ours; nothing here re-measures them.
PAPER_EELS = {"RL + FFT (K = 75)": 3.8, "RL + LSR": 2.5}


@dataclass(frozen=True)
class RobotCase:
    """What the report compares on one robot: its committed policy and committed gaits."""

    robot: str
    policy: str  # zoo entry whose policy.zip is the RL row
    gaits: tuple[tuple[str, str], ...]  # (row label, file relative to the project root)
    # ACF runs, each the keyframe cycles it fits (1: the method as published; more: the warm
    # start carried on, where a bend-twist chain's twists reach their stops); () for none.
    acf_cycles: tuple[int, ...] = (1,)


DEFAULT_CASES = (
    RobotCase(
        "eels",
        "eels-smooth",
        (
            ("tuned serpentoid (eq. 1, CMA-ES)", "studio/zoo/gaits/eels-serpentoid-tuned.json"),
            ("CMA-ES from RL + harmonic K = 4", "studio/zoo/gaits/eels-smooth-k4h-cma.json"),
            (
                "the same, steered (bend offsets, heading hold)",
                "studio/zoo/gaits/eels-smooth-k4h-cma-steer.json",
            ),
            (
                "CMA-ES from the line-keeping RL (zoo/eels-smooth-robust) + harmonic K = 8",
                "studio/zoo/gaits/eels-smooth-robust-k8h-cma.json",
            ),
            ("hand-made (U-joint sidewinder, K = 4)", "gaits/eels-fourier-k4h.json"),
        ),
        acf_cycles=(1, 3),
    ),
    RobotCase(
        "seels",
        "seels-straight",
        (
            ("tuned serpentoid (eq. 1, CMA-ES)", "studio/zoo/gaits/seels-serpentoid-tuned.json"),
            ("CMA-ES from RL + harmonic K = 2", "studio/zoo/gaits/seels-straight-k2h-cma.json"),
            (
                "the same, steered (yaw offsets, heading hold)",
                "studio/zoo/gaits/seels-straight-k2h-cma-steer.json",
            ),
            (
                "CMA-ES from the line-keeping RL (zoo/seels-robust) + harmonic K = 2",
                "studio/zoo/gaits/seels-robust-k2h-cma.json",
            ),
            ("hand-made (serpentoid, K = 4)", "gaits/seels-fourier-k4h.json"),
        ),
    ),
)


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
