"""Distillation fidelity: replayed distance of the fitted gait vs the rollout's, K = 1 … 16.

    python benchmarks/fit_distance.py ROLLOUT.npz [--k 1 2 4 8 16] [--modes harmonic independent]

For each K and fourier mode (and the serpentoid once) it fits the rollout's guarded set-points
(``studio.gaits.distill``), replays the gait closed-loop for the rollout's own duration
(``studio.sim.replay``: executor schedule, onboard guards) and prints the distance along the line
against the rollout's, with whether the gait would certify and the wall time of fit + certify
(``studio.gaits.pipeline.distil``, the path every distillation takes).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from shared.robot import load_robot
from studio.gaits.pipeline import distil
from studio.task.rollout import load_rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rollout", type=Path)
    parser.add_argument("--k", type=int, nargs="+", default=list(range(1, 17)))
    parser.add_argument("--modes", nargs="+", default=["harmonic", "independent"])
    parser.add_argument(
        "--projection",
        nargs="+",
        choices=["scale", "lowpass", "constrained"],
        default=["scale"],
        help="how a fit is made certifiable (studio.gaits.distill.project); several: side by side",
    )
    parser.add_argument("--no-serpentoid", action="store_true")
    args = parser.parse_args()
    rollout = load_rollout(args.rollout)
    robot = load_robot(str(rollout.meta["robot"]))
    duration = float(rollout.time[-1])
    reference = float(rollout.distance[-1])
    end = rollout.meta["end"]
    print(f"{args.rollout}: {robot.name}, {reference:.2f} m in {duration:.1f} s ({end})")
    print(
        f"{'form':<22} {'K':>3} {'project':>11} {'rms rad':>8} {'wall s':>6} {'replay m':>9} "
        f"{'ratio':>6} {'lat m':>6}  certified"
    )
    cases = []
    for mode in args.modes:
        cases += [("fourier", k, mode == "harmonic", p) for k in args.k for p in args.projection]
    if not args.no_serpentoid:
        cases.append(("serpentoid", 1, False, "scale"))  # last: its curve_fit is the slowest
    for form, k, harmonic, projection in cases:
        started = time.perf_counter()
        distilled = distil(
            rollout,
            robot,
            form=form,
            k=k,
            harmonic=harmonic,
            duration=duration,
            name="bench",
            projection=projection,
        )
        fit_s = time.perf_counter() - started  # fit, certification and replay together
        summary, result = distilled.summary, distilled.certification
        replay = result.replay
        metrics = replay.metrics() if replay is not None else None
        distance = metrics.distance if metrics is not None else float("nan")
        lateral = metrics.lateral_divergence if metrics is not None else float("nan")
        why = (
            "yes"
            if result.passed
            else "no: " + (result.reasons[0].split(":")[0] + ":" + result.reasons[0].split(":")[1])
        )
        name = f"{form} {'harmonic' if harmonic else 'independent'}" if form == "fourier" else form
        print(
            f"{name:<22} {k:>3} {projection:>11} {summary.residual_rms.mean():>8.4f} {fit_s:>6.1f} "
            f"{distance:>9.2f} {distance / reference:>6.3f} {lateral:>6.2f}  {why}",
            flush=True,
        )


if __name__ == "__main__":
    main()
