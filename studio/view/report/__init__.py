"""``snakegait-studio report``: the paper's comparison, regenerated from the committed artefacts.

One command writes ``DIR/REPORT.md`` and its PNG figures.  Per robot, one row per
gait, every gait judged the same way — certified by :func:`studio.gaits.certify.certify` (bounds and
the closed-loop replay through the onboard guards) and measured over the RL rollout's own span
from rest (600 policy steps of 50 ms = 30 s, or less where the policy's episode ended at its
goal; a gait's span starts with its ramp-in):

* **RL policy** — the committed zoo policy's deterministic rollout (the robot description's
  2 ms physics, seed 0);
* **RL + FFT** — independent top-K frequencies (paper eq. 8) at the chosen K;
* **RL + harmonic K** — K harmonics of one fundamental;
* **RL + LSR** — the serpentoid (eq. 9) by least squares;
* **ACF** — annealed chain fitting and keyframe wave extraction (Hatton & Choset 2010,
  :mod:`studio.gaits.acf`), with its windup and jump events;
* **tuned serpentoid** — eq. 1 tuned by CMA-ES (:mod:`studio.gaits.serpentoid_tune`), committed;
* **CMA-ES** — direct search in the certified space from the distilled RL gait
  (:mod:`studio.gaits.search`), committed;
* **hand-made** — the ready open-loop gait the project started from (``gaits/``).

Then the K ablation (replayed / RL distance for harmonic K and independent K, paper fig. 7
right) with each rollout's frequency distribution (fig. 7 left), joint-angle plots of a head,
middle and tail joint (figs. 4 and 6), the ACF joints with windup and jumps marked (fig. 5),
top-down paths with the line and corridor, every certified gait replayed on the model variants
of :data:`studio.gaits.robustness.STANDARD_VARIANTS` (distance, lateral divergence, heading change,
share of the motion that is rolling), and the committed policies' training curves.

Every number comes from a run this command makes, from an artefact whose SHA-256 it prints, or
(the paper's own figures) is quoted and marked so.  The work runs in ``workers`` processes.

The work is split by job: :mod:`.settings` (configure: the cases and settings),
:mod:`.measure` (measure and run: rows, jobs, :func:`run`), :mod:`.figures` and :mod:`.markdown`
(render); the command line is ``studio.cli.report``.
"""

from studio.view.report.figures import (
    figure_ablation,
    figure_acf,
    figure_joints,
    figure_paths,
    figure_training,
)
from studio.view.report.markdown import figure_files, write_report, write_timings
from studio.view.report.measure import AcfOutcome, RobotResults, Row
from studio.view.report.runner import Timings, run
from studio.view.report.settings import (
    CASES_FILE,
    DEFAULT_CASES,
    PAPER_EELS,
    QUICK,
    ReportSettings,
    RobotCase,
    load_cases,
)

__all__ = [
    "CASES_FILE",
    "DEFAULT_CASES",
    "PAPER_EELS",
    "QUICK",
    "AcfOutcome",
    "ReportSettings",
    "RobotCase",
    "RobotResults",
    "Row",
    "Timings",
    "figure_ablation",
    "figure_acf",
    "figure_files",
    "figure_joints",
    "figure_paths",
    "figure_training",
    "load_cases",
    "run",
    "write_report",
    "write_timings",
]
