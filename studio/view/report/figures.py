"""Rendering the report's figures (matplotlib, headless): the K ablation, joints, ACF, paths and
training curves."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from shared.robot import RobotDescription, load_robot
from studio.artefacts import ZOO
from studio.extras import require
from studio.view.report.measure import AcfOutcome, RobotResults, Row
from studio.view.report.settings import RobotCase

FloatArray = npt.NDArray[np.float64]


# --- figures ---------------------------------------------------------------------------------


def _pyplot() -> Any:
    """matplotlib's pyplot on the file-only Agg backend (imported on first use: the backend
    must be chosen before pyplot is imported, and only the figures need it)."""
    require("matplotlib").use("Agg")
    return require("matplotlib.pyplot")


def _save(fig: Any, out: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    _pyplot().close(fig)
    return name


def rl_ratio(row: Row, reference: float) -> float:
    return row.distance / reference if row.certified else math.nan


def figure_ablation(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    reference = result.rows[0].distance
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    t, q = result.rollout.setpoint_time, result.rollout.setpoint
    q = q - q.mean(axis=0)
    dt = float(np.median(np.diff(t)))
    amplitude = 2.0 * np.abs(np.fft.rfft(q, axis=0)) / q.shape[0]
    freqs = np.fft.rfftfreq(q.shape[0], dt)
    keep = freqs <= 6.0
    left.plot(freqs[keep], amplitude[keep].mean(axis=1))
    left.set(
        xlabel="frequency (Hz)",
        ylabel="mean amplitude over joints (rad)",
        title=f"{result.case.robot}: frequency distribution of the RL set-points",
    )
    for name, rows in (("harmonic", result.harmonic), ("independent", result.independent)):
        ks = sorted(rows)
        right.plot(ks, [rl_ratio(rows[k], reference) for k in ks], "o-", label=name)
    right.axhline(1.0, color="grey", lw=0.8)
    right.axhline(0.95, color="grey", lw=0.8, ls="--", label="0.95 (the distillation goal)")
    right.set_xscale("log")
    right.set(
        xlabel="K",
        ylabel="replayed distance / RL distance (certified only)",
        title=f"{result.case.robot}: K ablation",
    )
    right.legend()
    return _save(fig, out, f"{result.case.robot}-k-ablation.png")


def _joints_shown(robot: RobotDescription) -> list[int]:
    """A head, a middle and a tail joint; on a bend-twist chain, bends (they carry the wave)."""
    kinds = [j.kind for j in robot.joints]
    pick = [i for i, k in enumerate(kinds) if k == "bend"] or list(range(robot.n_joints))
    return [pick[0], pick[len(pick) // 2], pick[-1]]


def figure_joints(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    robot = load_robot(result.case.robot)
    shown = _joints_shown(robot)
    fig, axes = plt.subplots(len(shown), 1, figsize=(11, 2.4 * len(shown)), sharex=True)
    rows = result.rows[:4]  # RL, FFT, harmonic, LSR
    for ax, j in zip(axes, shown, strict=True):
        for row in rows:
            ax.plot(row.time, row.commanded[:, j], lw=1.0, label=row.label)
        ax.set(ylabel=f"{robot.joints[j].name} (rad)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set(xlabel="time (s)")
    fig.suptitle(f"{robot.name}: commanded joint angles, RL and its formulas")
    return _save(fig, out, f"{robot.name}-joints.png")


def figure_acf(result: RobotResults, acf: AcfOutcome, out: Path) -> str:
    plt = _pyplot()
    robot = load_robot(result.case.robot)
    counts = np.zeros(robot.n_joints)
    for j, _ in acf.windup + acf.jumps:
        counts[j] += 1
    shown = list(np.argsort(-counts, kind="stable")[:3])
    fig, axes = plt.subplots(len(shown), 1, figsize=(11, 2.4 * len(shown)), sharex=True)
    for ax, j in zip(axes, shown, strict=True):
        ax.plot(acf.t, acf.q[:, j], lw=1.0, label="keyframe waves")
        ax.plot(acf.keyframe_t, acf.keyframe_q[:, j], "k.", label="keyframes")
        for joint, at in acf.windup:
            if joint == j:
                ax.axvline(at, color="red", lw=0.8)
        for joint, at in acf.jumps:
            if joint == j:
                ax.axvline(at, color="orange", lw=0.8, ls="--")
        lower, upper = robot.joints[j].position_limit
        ax.axhline(lower, color="grey", lw=0.6)
        ax.axhline(upper, color="grey", lw=0.6)
        ax.set(ylabel=f"{robot.joints[j].name} (rad)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set(xlabel="time (s)  (red: windup at a stop, orange dashed: jump)")
    cycles = "" if acf.cycles == 1 else f", keyframes fitted over {acf.cycles} cycles"
    fig.suptitle(f"{robot.name}: annealed chain fitting{cycles}, windup and jumps")
    suffix = "" if acf.cycles == 1 else f"-{acf.cycles}-cycles"
    return _save(fig, out, f"{robot.name}-acf{suffix}.png")


def figure_paths(result: RobotResults, out: Path) -> str:
    plt = _pyplot()
    corridor = float(result.rollout.meta.get("corridor", 2.0))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    for row in result.rows:
        ax.plot(row.path[:, 0], row.path[:, 1], lw=1.0, label=row.label)
    ax.axhline(0.0, color="black", lw=0.8)
    for side in (-corridor, corridor):
        ax.axhline(side, color="grey", lw=0.8, ls="--")
    ax.set(
        xlabel="along the line (m)",
        ylabel="across (m)",
        title=f"{result.case.robot}: paths from above (line, {corridor} m corridor)",
    )
    ax.set_ylim(-3 * corridor, 3 * corridor)
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, out, f"{result.case.robot}-paths.png")


def figure_training(cases: Sequence[RobotCase], out: Path) -> str:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for case in cases:
        with (ZOO / case.policy / "learning_curve.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        steps = [float(r["timesteps"]) for r in rows]
        axes[0].plot(steps, [float(r["distance"]) for r in rows], label=f"zoo/{case.policy}")
        axes[1].plot(
            steps, [float(r["lateral_divergence"]) for r in rows], label=f"zoo/{case.policy}"
        )
        if rows and "distilled_distance" in rows[0]:
            axes[0].plot(
                steps,
                [float(r["distilled_distance"] or "nan") for r in rows],
                ls="--",
                label=f"zoo/{case.policy}: certified K = 4 replay",
            )
    axes[0].set(
        xlabel="timesteps", ylabel="distance along the line (m)", title="evaluation rollouts"
    )
    axes[1].set(xlabel="timesteps", ylabel="lateral divergence (m)", yscale="log")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    return _save(fig, out, "training-curves.png")
