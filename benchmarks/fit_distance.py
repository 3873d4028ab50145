"""Distillation fidelity: replayed distance of the fitted gait vs the rollout's, K = 1 … 16.

    python benchmarks/fit_distance.py ROLLOUT.npz [--k 1 2 4 8 16] [--modes harmonic independent]
        [--signal setpoint|commanded|position] [--law position|rate-feedforward]
        [--steer [--axis y|z] [--draws N]]

For each K and fourier mode (and the serpentoid once) it fits the rollout's guarded set-points
(``--signal``: or the policy's commanded set-points before the guards, or the measured joint
angles; ``studio.gaits.periodic``, ``studio.gaits.limits``), replays the gait closed-loop for the
rollout's own duration
(``studio.sim.replay``: executor schedule, onboard guards) and prints the distance along the line
against the rollout's, with whether the gait would certify and the wall time of fit + certify
(``studio.gaits.pipeline.distil``, the path every distillation takes).

``--steer`` (the K ablation with steering on): each fit also gets a steering block
(``studio.gaits.steering.add_steering``, the offset family; ``--axis z`` for SEELS's yaw joints)
and is replayed holding the task's line on its heading, over the same span: its distance and
lateral beside the open-loop ones, or why it could not be steered; with ``--draws N`` also its
ratio's mean ± standard deviation over N worlds the model does not know (µ, link masses), the
noise a rise or drop with K is judged against.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Literal

import numpy as np

from shared.gaitfile import GaitFile
from shared.robot import RobotDescription, load_robot
from studio.cli.args import LAW_CHOICES, command_law
from studio.errors import StudioError
from studio.gaits.pipeline import distil
from studio.gaits.steering import add_steering
from studio.sim.line import run_on_line
from studio.sim.physics import drawn_variant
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
        help="how a fit is made certifiable (studio.gaits.limits.project); several: side by side",
    )
    parser.add_argument(
        "--signal",
        choices=["setpoint", "commanded", "position"],
        default="setpoint",
        help="what is fitted: the guarded set-points (the default, the pipeline's), the "
        "policy's commanded ones, or the measured joint angles",
    )
    parser.add_argument(
        "--law",
        choices=LAW_CHOICES,
        default="position",
        help="the command law every fit is made, certified and replayed under (shared.command_law)",
    )
    parser.add_argument("--no-serpentoid", action="store_true")
    parser.add_argument("--steer", action="store_true", help="also steer each fit (module text)")
    parser.add_argument("--axis", choices=["y", "z"], help="--steer: bends about this axis only")
    parser.add_argument(
        "--draws",
        type=int,
        default=0,
        help="--steer: also replay each steered fit in this many worlds the model does not know "
        "(µ ∈ U(0.8, 1.2), link masses × U(0.9, 1.1), seed 0 and on) and print the ratio's "
        "mean ± standard deviation over them (the noise a K ablation is judged against)",
    )
    args = parser.parse_args()
    if args.draws < 0:
        parser.error("--draws must be ≥ 0")
    rollout = load_rollout(args.rollout)
    robot = load_robot(str(rollout.meta["robot"]))
    duration = float(rollout.time[-1])
    reference = float(rollout.distance[-1])
    end = rollout.meta["end"]
    print(
        f"{args.rollout}: {robot.name}, {reference:.2f} m in {duration:.1f} s ({end}); fitting "
        f"its {args.signal} signal, {args.law} law"
    )
    print(
        f"{'form':<22} {'K':>3} {'project':>11} {'rms rad':>8} {'wall s':>6} {'replay m':>9} "
        f"{'ratio':>6} {'lat m':>6}  certified"
        + (f"  {'steered m':>9} {'ratio':>6} {'lat m':>6}  slowed" if args.steer else "")
        + (f"  ratio over {args.draws} worlds" if args.steer and args.draws else "")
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
            signal=args.signal,
            command_law=command_law(args.law),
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
            f"{distance:>9.2f} {distance / reference:>6.3f} {lateral:>6.2f}  {why}"
            + (
                "  "
                + steered_row(distilled.gait, robot, duration, reference, args.axis, args.draws)
                if args.steer
                else ""
            ),
            flush=True,
        )


def steered_row(
    gait: GaitFile,
    robot: RobotDescription,
    duration: float,
    reference: float,
    axis: Literal["y", "z"] | None,
    draws: int = 0,
) -> str:
    """The fit steered on the task's line: distance, its ratio to the policy's, lateral; or
    why it could not be steered (a family whose turn is not monotone in u is refused); with
    ``draws``, the ratio's mean ± standard deviation over that many perturbed worlds (the
    policy's nominal distance as the reference in each)."""
    try:
        steered, _, factor = add_steering(gait, robot, axis=axis)
    except StudioError as exc:
        return f"not steered: {str(exc).split(':')[-1].strip()[:60]}"
    run = run_on_line(steered, robot, True, 0.0, None, duration)  # the open-loop replay's span
    row = (
        f"{run.distance:>9.2f} {run.distance / reference:>6.3f} {run.lateral_max:>6.2f}"
        f"  ×{factor:.3f}"  # the frequencies' scale for the steered rate bound's headroom
    )
    if not draws:
        return row
    rng = np.random.default_rng(0)
    ratios = []
    for draw in range(draws):
        world = drawn_variant(rng, f"draw {draw}")
        ratios.append(run_on_line(steered, robot, True, 0.0, world, duration).distance / reference)
    return row + f"  {np.mean(ratios):.3f} ± {np.std(ratios, ddof=1) if draws > 1 else 0.0:.3f}"


if __name__ == "__main__":
    main()
