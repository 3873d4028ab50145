"""The one CMA-ES loop of the studio's searches (``search``, ``tune``): ask a generation, score
it, keep the best, tell the strategy, report progress, within a budget of evaluations.

The strategy is the ``cma`` package's ``CMAEvolutionStrategy``, made by the caller with its own
options (seed, bounds, population).  The last generation may be cut short by the budget; a
partial generation is scored but not told (CMA-ES updates from whole generations only).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Point = TypeVar("Point")  # what a caller keeps of a candidate (its x, or its projected parameters)
Result = TypeVar("Result")  # what scoring a candidate gave


@dataclass(frozen=True)
class Outcome(Generic[Point, Result]):
    best_point: Point
    best: Result
    evaluations: int  # the start's included
    history: list[tuple[int, float]]  # (evaluations, best score) after each generation


def run_strategy(
    strategy: Any,
    budget: int,
    evaluate: Callable[[Sequence[FloatArray]], Sequence[tuple[Point, Result]]],
    score: Callable[[Result], float],
    rank: Callable[[Result], float],
    start: tuple[Point, Result],
    progress: Callable[[int, float], None] | None = None,
) -> Outcome[Point, Result]:
    """Generations of ``strategy`` until it stops or ``budget`` evaluations (the start's
    counted) are spent.  ``evaluate(points)`` scores a generation: (what to keep, result) per
    point; the best is the highest ``score``; the strategy is told ``rank`` (lower is better);
    ``progress(evaluations, best score)`` after each generation."""
    best_point, best = start
    evaluations = 1
    history = [(evaluations, score(best))]
    while not strategy.stop() and evaluations < budget:
        points = strategy.ask()[: budget - evaluations]
        results = evaluate([np.asarray(x) for x in points])
        evaluations += len(points)
        for kept, result in results:
            if score(result) > score(best):
                best_point, best = kept, result
        if len(points) == strategy.popsize:
            strategy.tell(points, [rank(result) for _, result in results])
        history.append((evaluations, score(best)))
        if progress is not None:
            progress(evaluations, score(best))
    return Outcome(best_point, best, evaluations, history)
