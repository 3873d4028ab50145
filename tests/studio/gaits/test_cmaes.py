"""The one CMA-ES loop (studio.gaits.cmaes) on a real ``cma`` strategy and a known function."""

from __future__ import annotations

import numpy as np
import pytest

from studio.gaits.cmaes import run_strategy

cma = pytest.importorskip("cma")


def _strategy(popsize: int = 6) -> object:
    return cma.CMAEvolutionStrategy(
        np.full(3, 2.0), 0.5, {"seed": 3, "popsize": popsize, "verbose": -9}
    )


def _generation(seen: list[tuple[float, ...]]):
    def evaluate(points):
        out = []
        for x in points:
            seen.append(tuple(x))
            out.append((np.array(x), -float(np.sum((x - 1.0) ** 2))))  # best at x = 1
        return out

    return evaluate


def test_keeps_the_best_evaluated_point_and_spends_exactly_the_budget() -> None:
    seen: list[tuple[float, ...]] = []
    progress: list[tuple[int, float]] = []
    start = (np.full(3, 2.0), -3.0)
    outcome = run_strategy(
        _strategy(),
        20,  # the start, three whole generations of 6, and one cut to 1
        _generation(seen),
        score=lambda r: r,
        rank=lambda r: -r,
        start=start,
        progress=lambda n, best: progress.append((n, best)),
    )
    assert outcome.evaluations == 20 == 1 + len(seen)
    scores = [-float(np.sum((np.array(x) - 1.0) ** 2)) for x in seen]
    assert outcome.best == max(scores)
    assert tuple(outcome.best_point) == seen[int(np.argmax(scores))]
    assert [n for n, _ in outcome.history] == [1, 7, 13, 19, 20]
    assert progress == outcome.history[1:]
    bests = [b for _, b in outcome.history]
    assert bests == sorted(bests)  # never forgets a better point
    assert outcome.best > -3.0  # it moved toward x = 1


def test_a_start_nothing_beats_is_kept() -> None:
    outcome = run_strategy(
        _strategy(),
        7,
        lambda points: [(np.array(x), -1e9) for x in points],
        score=lambda r: r,
        rank=lambda r: -r,
        start=("start", 0.0),
    )
    assert outcome.best_point == "start" and outcome.best == 0.0


def test_a_cut_generation_is_not_told() -> None:
    strategy = _strategy()
    run_strategy(
        strategy,
        1 + 6 + 2,
        _generation([]),
        score=lambda r: r,
        rank=lambda r: -r,
        start=(None, -np.inf),
    )
    assert strategy.countiter == 1  # the whole generation was told, the two left over were not
