"""Many training runs at once on Ray Tune: seeds × a grid of settings, one run folder each, and
the best policy per seed by the project's own selection rule.

``snakegait-studio sweep CONFIG --robot R --seeds 0-3 --grid ppo.learning_rate=1e-4,3e-5 --out
DIR`` starts one trial per seed and grid point.  A trial is an ordinary training run
(:func:`studio.learn.train.train`) in ``DIR/runs/<trial>/`` — its config, checkpoints, learning
curve and best policy, as ``train`` writes them, resumable with ``train --resume`` — and reports
each evaluation to Tune.  When every trial has ended, ``DIR/sweep.md`` and ``DIR/sweep.json``
give each trial's kept policy and, per seed, the best of them: among runs that select on the
evaluation score (``select_on = "policy"`` or ``"distilled"``) the higher score, the way a run
keeps its own best; among runs that select on speed, :func:`studio.learn.evaluation.is_better` over
their kept evaluations.  A trial whose run never kept a policy has none to offer.

``--address``: where Ray runs (``studio.sim.cluster``): by default a Ray started on this machine
for the sweep, with one trial per ``--cpus-per-trial`` CPUs at a time; a cluster's head address
runs the trials on its nodes, which need the project installed and ``DIR`` on a filesystem they
all see (docs/cluster.md).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from studio.errors import ConfigError
from studio.extras import require
from studio.learn.config import ExperimentConfig, PPOConfig, TrainConfig
from studio.learn.evaluation import is_better
from studio.learn.train import train
from studio.sim.cluster import connect
from studio.task.config import FLAT_NAMES, GROUPS, LineFollowConfig

TABLES: dict[str, type] = {"env": LineFollowConfig, "ppo": PPOConfig, "train": TrainConfig}


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``"0-19"``, ``"3"`` or ``"0,4,7-9"``, in order, each once."""
    seeds: list[int] = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if match is None:
            raise ConfigError(f"seeds {text!r}: give N, N-M or a comma list of them")
        low, high = int(match[1]), int(match[2] or match[1])
        if high < low:
            raise ConfigError(f"seeds {part.strip()!r}: the range runs backwards")
        seeds += [s for s in range(low, high + 1) if s not in seeds]
    return seeds


def _value(text: str) -> Any:
    """A grid value as TOML reads it (1e-4, 8, true, [64, 64]); a bare word stays a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``TABLE.KEY=V1,V2,…`` items as {``TABLE.KEY``: values}; TABLE is env, ppo or train and
    KEY one of its settings (in env's own tables: ``env.reward.c1_safety``; the flat name of
    before the grouping, ``env.c1_safety``, is read as that).  A list value goes in brackets:
    ``ppo.net_arch=[64,64],[128,128]``."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        table, dot, name = key.strip().partition(".")
        if not sep or not dot or not values.strip():
            raise ConfigError(
                f"grid {item!r}: give TABLE.KEY=V1,V2 (e.g. ppo.learning_rate=1e-4,3e-5)"
            )
        if table not in TABLES:
            raise ConfigError(f"grid {item!r}: the table is env, ppo or train, not {table!r}")
        if table == "env" and name in FLAT_NAMES:
            name = ".".join(FLAT_NAMES[name])
        if name not in _settings(table):
            raise ConfigError(f"grid {item!r}: [{table}] has no setting {name!r}")
        parts = re.split(r",(?![^\[]*\])", values)  # commas outside brackets
        grid[f"{table}.{name}"] = [_value(p.strip()) for p in parts]
    return grid


def _settings(table: str) -> set[str]:
    """The dotted names of a table's settings (env's own tables': ``reward.c1_safety`` …)."""
    names = {f.name for f in fields(TABLES[table])}
    if table == "env":  # FLAT_NAMES says where every setting of env's tables lives
        names = (names - set(GROUPS)) | {f"{group}.{name}" for group, name in FLAT_NAMES.values()}
    return names


def with_settings(config: ExperimentConfig, settings: dict[str, Any]) -> ExperimentConfig:
    """``config`` with ``{TABLE.KEY: value}`` applied, each checked as the config file's is."""
    tables = {"env": asdict(config.env), "ppo": asdict(config.ppo), "train": asdict(config.train)}
    for key, value in settings.items():
        *path, name = key.split(".")
        values = tables
        for table in path:
            values = values[table]
        values[name] = value
    ppo: dict[str, Any] = dict(tables["ppo"], net_arch=tuple(tables["ppo"]["net_arch"]))
    try:
        return ExperimentConfig(
            env=LineFollowConfig.from_mapping(tables["env"]),
            ppo=PPOConfig(**ppo),
            train=TrainConfig(**tables["train"]),
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"grid settings {settings}: {exc}") from exc


def _label(seed: int, point: dict[str, Any]) -> str:
    """A trial's folder name: the seed and its grid values."""
    words = [f"seed{seed}"] + [
        f"{key.rpartition('.')[2]}={json.dumps(value).replace(' ', '')}"
        for key, value in point.items()
    ]
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "_", "-".join(words))


@dataclass(frozen=True)
class Trial:
    """One run of a sweep and what it kept (``best``: its best_metrics.json, None if none)."""

    name: str
    seed: int
    point: dict[str, Any]
    folder: Path
    best: dict[str, Any] | None


def _run_trial(
    params: dict[str, Any],
    config: ExperimentConfig,
    robot: str,
    runs: str,
    plan: dict[str, tuple[int, dict[str, Any]]],
) -> None:
    """A Tune trial (a module-level function, so every Ray worker imports it): one training run,
    each of its evaluations reported to Tune."""
    tune = require("ray.tune")
    seed, point = plan[params["name"]]
    folder = Path(runs) / params["name"]

    def report(row: dict[str, Any]) -> None:
        tune.report({k: v for k, v in row.items() if isinstance(v, int | float | bool)})

    resume = (folder / "checkpoint.zip").exists()  # a trial Tune restarts carries on
    train(
        robot,
        folder,
        with_settings(config, point),
        seed=seed,
        resume=resume,
        progress=False,
        on_evaluation=report,
    )


def sweep(
    config: ExperimentConfig,
    robot: str,
    out: Path,
    seeds: Sequence[int],
    grid: dict[str, list[Any]] | None = None,
    address: str | None = None,
    cpus_per_trial: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> list[Trial]:
    """Train every seed × grid point on Ray Tune (see the module text); returns the trials,
    in order.  Raises FileExistsError on an ``out`` that holds another sweep's runs."""
    if not seeds:
        raise ConfigError("a sweep needs at least one seed")
    if not cpus_per_trial > 0:
        raise ConfigError(f"cpus_per_trial must be positive, got {cpus_per_trial}")
    grid = grid or {}
    points = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    for point in points:
        with_settings(config, point)  # every grid point checked before anything starts
    out.mkdir(parents=True, exist_ok=True)
    runs = out / "runs"
    plan = [(seed, point, _label(seed, point)) for seed in seeds for point in points]
    previous = out / "sweep-plan.json"
    plan_text = json.dumps([[s, p, n] for s, p, n in plan], sort_keys=True)
    if previous.exists() and previous.read_text() != plan_text:
        raise FileExistsError(f"{out} holds another sweep; give a new --out")
    previous.write_text(plan_text)
    ray = require("ray")
    tune = require("ray.tune")
    started = connect(address)
    try:
        names = {name: (seed, point) for seed, point, name in plan}
        trainable = tune.with_resources(
            tune.with_parameters(
                _run_trial, config=config, robot=robot, runs=str(runs.resolve()), plan=names
            ),
            {"cpu": cpus_per_trial},
        )
        tuner = tune.Tuner(
            trainable,
            param_space={"name": tune.grid_search(list(names))},
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(out.resolve()),
                verbose=1 if progress is not None else 0,  # Tune's trial table
                failure_config=tune.FailureConfig(fail_fast=False),
            ),
        )
        results = tuner.fit()
    finally:
        if started:
            ray.shutdown()
    errors = [str(r.error) for r in results if r.error is not None]
    trials = [_trial(runs / name, seed, point, name) for seed, point, name in plan]
    write_table(trials, out, train_settings=config.train)
    if errors and progress is not None:
        progress(f"{len(errors)} trial(s) failed: {errors[0][:300]}")
    return trials


def _trial(folder: Path, seed: int, point: dict[str, Any], name: str) -> Trial:
    best_file = folder / "best_metrics.json"
    best = json.loads(best_file.read_text()) if best_file.exists() else None
    return Trial(name, seed, point, folder, best)


def best_per_seed(trials: Sequence[Trial], settings: TrainConfig) -> dict[int, Trial | None]:
    """Per seed, the trial whose kept policy the selection rule prefers (None: no trial kept
    one).  A tie keeps the earlier trial, as a run keeps its earlier best."""
    chosen: dict[int, Trial | None] = {}
    for seed in dict.fromkeys(t.seed for t in trials):
        kept = [(t, t.best) for t in trials if t.seed == seed and t.best is not None]
        top = max((float(b["counting_speed"]) for _, b in kept), default=-math.inf)
        best: tuple[Trial, dict[str, Any]] | None = None
        for trial, metrics in kept:
            if best is None or _prefers(metrics, best[1], top, settings.speed_tie):
                best = (trial, metrics)
        chosen[seed] = None if best is None else best[0]
    return chosen


def _prefers(new: dict[str, Any], kept: dict[str, Any], top_speed: float, tie: float) -> bool:
    """Whether the selection rule prefers kept evaluation ``new`` to ``kept`` (each a run's
    best_metrics.json): the higher score where both were selected on it, else ``is_better``."""
    if "score" in new and "score" in kept:
        return tuple(new["score"]) > tuple(kept["score"])
    return is_better(
        float(new["counting_speed"]),
        float(new["lateral_divergence"]),
        float(kept["counting_speed"]),
        float(kept["lateral_divergence"]),
        top_speed,
        tie,
    )


def _relative(path: Path, out: Path) -> str:
    """``path`` as seen from ``out`` (the sweep folder moves as one)."""
    return os.path.relpath(path.resolve(), out.resolve())


def write_table(trials: Sequence[Trial], out: Path, train_settings: TrainConfig) -> str:
    """``out/sweep.md`` (every trial, then the best per seed) and ``out/sweep.json``."""
    best = best_per_seed(trials, train_settings)

    def cells(t: Trial) -> str:
        b = t.best
        if b is None:
            return "no policy kept | | | |"
        return (
            f"{b['counting_speed']:.3f} | {b['lateral_divergence']:.3f} | {b['distance']:.2f} "
            f"| {b['timesteps']} |"
        )

    lines = [
        "| trial | seed | settings | counting speed, m/s | lateral, m | distance, m | at step |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in trials:
        settings = ", ".join(f"{k}={v}" for k, v in t.point.items()) or "config's"
        lines.append(f"| {t.name} | {t.seed} | {settings} | {cells(t)}")
    lines += ["", "Best policy per seed (the project's selection rule):", ""]
    lines += ["| seed | trial | policy |", "|---|---|---|"]
    for seed, trial in best.items():
        policy = "none kept" if trial is None else _relative(trial.folder / "best_policy.zip", out)
        lines.append(f"| {seed} | {trial.name if trial else '-'} | {policy} |")
    text = "\n".join(lines) + "\n"
    (out / "sweep.md").write_text(text)
    (out / "sweep.json").write_text(
        json.dumps(
            {
                "trials": [
                    {
                        "name": t.name,
                        "seed": t.seed,
                        "point": t.point,
                        "folder": str(t.folder),
                        "best": t.best,
                    }
                    for t in trials
                ],
                "best_per_seed": {str(seed): (t.name if t else None) for seed, t in best.items()},
            },
            indent=2,
        )
        + "\n"
    )
    return text
