"""Rendering the report's document: its tables, the machine and artefacts it was made on, and
:func:`write_report`, which writes REPORT.md beside the figures."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import math
import os
import platform
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from shared import __version__
from studio.artefacts import PACKAGE_ROOT, ZOO, shown
from studio.sim.physics import ModelVariant
from studio.task.rollout import file_hash
from studio.view.report.figures import (
    figure_ablation,
    figure_acf,
    figure_joints,
    figure_paths,
    figure_training,
    rl_ratio,
)
from studio.view.report.measure import RobotResults, Row
from studio.view.report.runner import Timings
from studio.view.report.settings import PAPER_EELS, ReportSettings

FloatArray = npt.NDArray[np.float64]


# --- the document ----------------------------------------------------------------------------


def _machine() -> str:
    """CPU model and the numeric libraries' versions: the RL rows depend on them."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = []
    for name in ("numpy", "torch", "mujoco"):
        try:
            versions.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            continue
    return f"{model}, {os.cpu_count()} cores; {', '.join(versions)}"


MACHINE_NOTE = (
    "Which rows depend on the machine: those of the RL policy's rollout — the policy row, its "
    "distillations and the K ablation. On one machine they repeat to the last digit (the "
    "rollout of `zoo/eels-smooth` is bit-identical run after run, with 1 or 2 torch threads), "
    "but torch's CPU kernels differ in the last bits between CPU models, and the contact "
    "dynamics amplify that: the same rollout went 38.72 m on the VM of 2026-12-15 and 38.70 m "
    "on that of 2026-12-20, and the fits downstream of it moved by up to 0.2 of the RL "
    "distance. The other rows replay committed formulas, with no policy in the loop."
)


def _commit() -> str:
    if not (PACKAGE_ROOT / ".git").exists():  # installed: never some enclosing repo's commit
        return "unknown (not a git checkout)"
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=PACKAGE_ROOT,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            check=False,
            cwd=PACKAGE_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return done.stdout.strip() + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"


def _f(value: float, digits: int = 2) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}f}"


def _yes(value: bool | None, why: str) -> str:
    if value is None:
        return "— (a policy)"
    return "yes" if value else f"**no**: {why.split(': ', maxsplit=1)[0]}"


def _table(result: RobotResults) -> list[str]:
    span = float(result.rollout.time[-1])
    reference = result.rows[0].distance
    ended = "; the episode ended at its goal" if "goal" in str(result.rollout.meta["end"]) else ""
    lines = [
        f"Span: {span:.2f} s from rest ({result.rollout.steps} policy steps{ended}).",
        "",
        "| gait | distance (m) | / RL | speed (m/s) | lateral max / final (m) | windup | jumps "
        "| peak torque (N·m) | max \\|twist\\| (rad) | certified |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in result.rows:
        lines.append(
            f"| {row.label} | {_f(row.distance)} | {_f(row.distance / reference, 3)} "
            f"| {_f(row.speed, 3)} | {_f(row.lateral_max)} / {_f(row.lateral_final)} "
            f"| {row.windup} | {row.jumps} | {_f(row.peak_torque, 1)} | {_f(row.max_twist)} "
            f"| {_yes(row.certified, row.why)} |"
        )
    if result.case.robot == "eels":
        lines += [
            "",
            "The paper's EELS figures (quoted, 600 steps, its own simulator): "
            + ", ".join(f"{k} {v} m" for k, v in PAPER_EELS.items())
            + " (LSR 66 % of FFT).",
        ]
    return lines


def _ablation_table(result: RobotResults) -> list[str]:
    reference = result.rows[0].distance
    return [
        *_ratio_rows("harmonic", result.harmonic, reference),
        "",
        *_ratio_rows("independent", result.independent, reference),
        "",
        "— : the fit did not certify (its first reason is in the data file).",
    ]


def _ratio_rows(name: str, rows: dict[int, Row], reference: float) -> list[str]:
    """A K ablation's table: K, then the replayed / RL distance of each K's fit."""
    ks = sorted(rows)
    return [
        "| K | " + " | ".join(str(k) for k in ks) + " |",
        "|---" * (len(ks) + 1) + "|",
        f"| {name} | " + " | ".join(_f(rl_ratio(rows[k], reference), 3) for k in ks) + " |",
    ]


def _robustness_table(result: RobotResults, variants: Sequence[ModelVariant]) -> list[str]:
    if not result.robustness:
        return ["No gait certified, so none was replayed on the model variants."]
    names = [v.name for v in variants]
    lines = [
        "Distance along the line (m) / lateral divergence (m) / body heading change (°); "
        "✗ where the replay diverged or the executor's tracking fault tripped.",
        "",
        "| gait | " + " | ".join(names) + " | worst distance | worst lateral | rolling share |",
        "|---" * (len(names) + 4) + "|",
    ]
    for label, results in result.robustness.items():
        cells = [
            f"{r.distance:.1f} / {r.lateral_max:.2f} / {math.degrees(r.heading_change):.0f}"
            + ("" if r.completed else " ✗")
            for r in results
        ]
        least = min(results, key=lambda r: r.distance)
        most = max(results, key=lambda r: r.lateral_max)
        lines.append(
            f"| {label} | " + " | ".join(cells) + f" | {least.distance:.1f} ({least.variant}) "
            f"| {most.lateral_max:.2f} ({most.variant}) | {results[0].rolling_share:.2f} |"
        )
    lines += [
        "",
        "Rolling share (nominal model, `studio.gaits.robustness.rolling_share`): the share of the "
        "links' ground speed that their spin about their own axes would give by rolling.",
    ]
    return lines


def _costs(settings: ReportSettings) -> list[str]:
    """What the committed policies and gaits cost to make (``studio/zoo/gaits/costs.json``)."""
    path = ZOO / "gaits" / "costs.json"
    if not path.exists():
        return []
    costs = json.loads(path.read_text())
    lines = [
        "## What each method cost",
        "",
        f"From `studio/zoo/gaits/costs.json` (`{file_hash(path)}`), measured when the artefacts "
        "were made; RL's figures are both training stages of the committed policy.",
        "",
        "| artefact | method | evaluations | wall | cores |",
        "|---|---|---|---|---|",
    ]
    wanted = {c.policy for c in settings.cases}
    names = {Path(p).name for c in settings.cases for _, p in c.gaits}
    for group, keep in (("policies", wanted), ("gaits", names)):
        for name, cost in costs.get(group, {}).items():
            if name in keep:
                lines.append(
                    f"| `{name}` | {cost['method']} | {cost['evaluations']:,} {cost['unit']} "
                    f"| {cost['wall_s'] / 60:.1f} min | {cost['cores']} |"
                )
    return [*lines, ""]


def _artefacts(settings: ReportSettings) -> list[str]:
    lines = ["| artefact | SHA-256 |", "|---|---|"]
    for case in settings.cases:
        paths = [ZOO / case.policy / "policy.zip"] + [p for _, p in case.gaits]
        for path in paths:
            lines.append(f"| `{shown(path)}` | `{file_hash(path)}` |")
    return lines


def write_report(
    results: Sequence[RobotResults], settings: ReportSettings, out: Path, wall_s: float
) -> Path:
    """``out/REPORT.md`` and its figures from ``results``; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, list[str]] = {}
    for result in results:
        names = [
            figure_ablation(result, out),
            figure_joints(result, out),
            figure_paths(result, out),
        ]
        names += [figure_acf(result, acf, out) for acf in result.acfs]
        figures[result.case.robot] = names
    training = figure_training(settings.cases, out)
    lines = [
        "# snakegait: the paper's comparison, regenerated",
        "",
        f"Generated by `snakegait-studio report` (studio {__version__}), commit {_commit()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, in {wall_s:.0f} s with "
        + (
            f"{settings.workers} worker processes"
            if settings.address is None
            else f"its jobs on Ray ({settings.address})"
        )
        + ". Rollouts: seed 0, deterministic, the robot "
        "description's 2 ms physics. Every gait is certified by `studio.gaits.certify` and "
        "measured "
        "over the RL rollout's span from rest (a gait's span starts with its ramp-in). "
        "Windup: a commanded twist reaching its ±2π stop; jumps: a commanded change larger "
        "than the set-point rate limit allows over its interval (for ACF: between keyframes; "
        "for the RL policy: between its 50 ms steps, before the executor's rate guard, which "
        "clamps them).",
        "",
        f"Machine: {_machine()}. {MACHINE_NOTE}",
        "",
        "## Artefacts",
        "",
        *_artefacts(settings),
        "",
        *_costs(settings),
    ]
    for result in results:
        robot = result.case.robot
        lines += ["", f"## {robot}", "", *_table(result), ""]
        for acf in result.acfs:
            lines += [
                f"ACF over {acf.cycles} keyframe cycle{'s' if acf.cycles > 1 else ''} "
                f"({settings.acf_keyframes} keyframes each, each warm-started from the one "
                f"before): mean RMS distance of the chain to the backbone "
                f"{acf.residual:.2g} m; {len(acf.windup)} windup and {len(acf.jumps)} "
                "jump events in its keyframe waves. Its row's gait is the harmonic K = 4 fit of "
                "those waves, projected into the limits: a periodic formula cannot carry a twist "
                "that keeps winding, so a certified ACF row has lost what wound up.",
                "",
            ]
        lines += [f"### {robot}: K ablation", "", *_ablation_table(result), ""]
        lines += [f"### {robot}: robustness to the model", ""]
        lines += [*_robustness_table(result, settings.variants), ""]
        lines += [f"### {robot}: figures", ""]
        lines += [f"![{name}]({name})" for name in figures[robot]]
    lines += ["", "## Training curves of the committed policies", "", f"![{training}]({training})"]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def figure_files(out: Path) -> list[Path]:
    """The figure files ``out/REPORT.md`` names, in order."""
    text = (out / "REPORT.md").read_text()
    names = [part.split(")")[0] for part in text.split("](")[1:]]
    return [out / name for name in names if name.endswith(".png")]


def write_timings(timings: Timings, path: Path) -> None:
    """``path`` as CSV: job, seconds it took in its worker, slowest first."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["job", "seconds"])
        for label, seconds in sorted(timings, key=lambda t: -t[1]):
            writer.writerow([label, f"{seconds:.3f}"])
