"""``snakegait-studio fit | certify | keygen | sign | distill``: rollout → signed, certified gait.

Every command writes nothing when it fails: a refused certification leaves the input file as it
was, and ``distill`` writes its gait (and signature) only once the gait is certified.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from shared.errors import SnakegaitError
from shared.gaiteval import coefficients, gait_bounds
from shared.gaitfile import GaitFile, load_gait, save_gait
from shared.gaitsig import sign_gait
from shared.minisign import SecretKey, generate_key, key_id_hex, load_secret_key, write_key_pair
from shared.robot import RobotDescription, load_robot
from studio.cli.args import add_fit, add_robot, command_law, taper_values
from studio.errors import ConfigError
from studio.gaits.certify import Certification, certify, retarget
from studio.gaits.mirror import mirror_image
from studio.gaits.periodic import FitSummary
from studio.gaits.pipeline import certification_summary, distil, fit_gait, fit_summary
from studio.gaits.search import PHASE_STEP, SearchResult, SearchSettings, search
from studio.gaits.serpentoid_tune import TuneResult, tune_serpentoid
from studio.gaits.steered_score import BlockOptions, Reference, policy_reference
from studio.sim.batch import available_cores
from studio.sim.replay import DEFAULT_DURATION
from studio.task.rollout import Rollout, file_hash, load_rollout


class DistillError(SnakegaitError):
    """A gait that could not be made or certified; the message says why."""


def add_commands(
    commands: argparse._SubParsersAction[argparse.ArgumentParser],
) -> None:
    fit = commands.add_parser(
        "fit",
        help="fit a gait formula to a rollout (uncertified)",
        description="Distil a rollout's periodic part into a fourier or serpentoid gait file.",
    )
    add_fit(fit)

    cert = commands.add_parser(
        "certify",
        help="prove a gait safe for a robot and write the certificate into it",
        description=(
            "Analytic bounds against the robot's limits, a dense sampled check, and a closed-loop "
            "MuJoCo replay through the onboard guards. Writes the certificate into GAIT, or "
            "refuses with the reasons (exit 2) and leaves GAIT untouched. With --retarget, a "
            "gait made for an earlier revision of the robot's description (same robot, same "
            "joints) is re-addressed to the current one and certified afresh; sign it again."
        ),
    )
    cert.add_argument("gait", type=Path)
    cert.add_argument(
        "--retarget",
        action="store_true",
        help="re-address a gait of an earlier description revision to the current one first",
    )
    add_robot(cert)
    cert.add_argument(
        "--replay-duration",
        type=float,
        help="s of a periodic gait replayed, and so the longest the executor runs it (default "
        "30); a gait with a duration is certified over all of it",
    )

    keygen = commands.add_parser(
        "keygen",
        help="make a minisign key pair for signing gaits",
        description="Write NAME.key (secret: keep it off the robot) and NAME.pub into DIR.",
    )
    keygen.add_argument("--out", type=Path, required=True, help="directory for the key pair")
    keygen.add_argument("--name", default="studio", help="file stem (default studio)")

    sign = commands.add_parser(
        "sign",
        help="sign a certified gait (writes GAIT.minisig)",
        description="Sign with minisign (Ed25519, prehashed); stock `minisign -V` accepts it.",
    )
    sign.add_argument("gait", type=Path)
    sign.add_argument("--key", type=Path, required=True, help="secret key from `keygen`")

    distill = commands.add_parser(
        "distill",
        help="fit, certify and sign in one go",
        description="Fit a rollout, certify the gait for ROBOT, sign it, print a summary.",
    )
    add_fit(distill)
    add_robot(distill)
    distill.add_argument("--key", type=Path, required=True, help="secret key from `keygen`")

    tune = commands.add_parser(
        "tune",
        help="tune the serpentoid baseline (paper eq. 1) by CMA-ES (writes a certified gait)",
        description=(
            "The classical baseline: eq. 1 (one travelling wave; offsets and amplitudes by joint "
            "parity, spatial and temporal frequency, the odd joints' phase lag) tuned by CMA-ES "
            "from the hand-made values, every candidate projected into the certified bounds and "
            "scored by its closed-loop replay as `search` scores (distance along the line less "
            "a cost for lateral divergence beyond --lateral-limit). The best is certified and "
            "written to --out. 200 replays of 30 s take 2-4 min on one core."
        ),
    )
    add_robot(tune)
    tune.add_argument("--budget", type=int, default=200, help="replays (default 200)")
    tune.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION,
        help=f"s of gait per replay (default {DEFAULT_DURATION:g})",
    )
    tune.add_argument(
        "--lateral-limit", type=float, default=0.5, help="m of divergence free of cost (0.5)"
    )
    tune.add_argument("--sigma", type=float, default=3.0, help="CMA-ES initial step (3.0)")
    tune.add_argument("--seed", type=int, default=0)
    tune.add_argument("--out", type=Path, required=True, help="gait file to write (.json)")

    search = commands.add_parser(
        "search",
        help="improve a gait by CMA-ES in the certified space (writes a certified gait)",
        description=(
            "Direct search from GAIT (e.g. a distilled one): CMA-ES moves each joint's offset and "
            "amplitude scale, every candidate kept inside the certified bounds and scored by its "
            "closed-loop replay (distance along the line, less a cost for lateral divergence "
            "beyond --lateral-limit). The best is certified and written to --out; sign it with "
            "`sign`. A budget of 300 replays of 30 s takes about 2 min on 2 cores (one worker per "
            "core; measured 95-110 s here)."
        ),
    )
    search.add_argument("gait", type=Path, help="starting gait file (.json)")
    add_robot(search)
    search.add_argument("--budget", type=int, default=300, help="replays (default 300)")
    search.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION,
        help=f"s of gait per replay (default {DEFAULT_DURATION:g})",
    )
    search.add_argument(
        "--lateral-limit", type=float, default=0.5, help="m of divergence free of cost (0.5)"
    )
    search.add_argument(
        "--lateral-weight",
        type=float,
        default=10.0,
        help="m of distance a m of divergence beyond the limit costs (10)",
    )
    search.add_argument(
        "--phases",
        action="store_true",
        help="also shift each joint in time (3J numbers): turns the direction of travel",
    )
    search.add_argument(
        "--frictions",
        type=float,
        nargs="+",
        default=(),
        metavar="MU",
        help="score each candidate on these ground friction coefficients, keeping the worst "
        "(e.g. 0.8 1.0 1.2: a gait that holds its line on all); default: the model's own",
    )
    search.add_argument("--sigma", type=float, default=0.5, help="CMA-ES initial step (0.5)")
    search.add_argument("--seed", type=int, default=0)
    search.add_argument(
        "--workers",
        type=int,
        default=available_cores(),
        help="processes a generation's replays run on (default: one per core); the result "
        "does not depend on it",
    )
    search.add_argument(
        "--address",
        help="run the replays on Ray instead: 'local' (a Ray started here) or a cluster's head "
        "(HOST:6379); needs the cluster extra, pip install 'snakegait[cluster]'",
    )
    search.add_argument(
        "--steered-worlds",
        type=int,
        default=0,
        metavar="N",
        help="score each candidate steered instead: given the block `steer` would give it and "
        "run holding a line in N drawn worlds (µ, link masses, the line's heading over "
        "--yaw-span, the IMU's default errors), scored on the heading-hold bar (0.5 m, 0.9 of "
        "the policy's distance; studio.gaits.steered_score); --budget then counts candidates, "
        "each N + 7 replays (8 worlds: 241 candidates took 36 min on 2 cores here); default 0: the "
        "open-loop score",
    )
    search.add_argument(
        "--world-seed",
        type=int,
        default=1000,
        help="seed of the steered worlds (default 1000; steering_hold.py's bar uses 0, so the "
        "result is judged in worlds the search has not seen)",
    )
    search.add_argument(
        "--yaw-span",
        type=float,
        nargs=2,
        default=(-15.0, 15.0),
        metavar=("LOW", "HIGH"),
        help="degrees from the gait's line the steered worlds' lines span, one per equal slice "
        "(default -15 15)",
    )
    search.add_argument(
        "--capsule-worlds",
        type=int,
        default=0,
        metavar="K",
        help="with --steered-worlds, K more worlds drawn the same way but with one-link-long "
        "capsules (steering_hold.py --capsules: the variant that moves a formula's travel "
        "angle), their lines again over --yaw-span; each candidate then N + K + 7 replays "
        "(default 0)",
    )
    search.add_argument(
        "--steer-axis",
        choices=("y", "z"),
        help="with --steered-worlds, the block each candidate is given tapers only the bends "
        "about this axis, as `steer --axis` (SEELS: z)",
    )
    search.add_argument(
        "--steer-u-max",
        type=float,
        metavar="U",
        help="with --steered-worlds, the block's |u| bound, as `steer --u-max` (SEELS: 0.13)",
    )
    search.add_argument(
        "--steer-taper",
        type=taper_values,
        metavar="V,V,…",
        help="with --steered-worlds, the block's taper, as `steer --taper`",
    )
    search.add_argument(
        "--steer-certified",
        action="store_true",
        help="with --steered-worlds, also certify each candidate's steering envelope (the "
        "analytic bounds and the u = ±u_max and reversing replays `steer` runs; 3 replays more "
        "each) and score one refused there as not steerable, so that the best is one `steer` "
        "accepts (a SEELS search's best was refused without it)",
    )
    search.add_argument(
        "--policy",
        type=Path,
        help="training run whose distance the steered score is measured against (default: the "
        "zoo run of GAIT's provenance policy_hash)",
    )
    search.add_argument(
        "--reference-distance",
        type=float,
        metavar="M",
        help="m in --duration s the steered score is measured against, instead of a policy's",
    )
    search.add_argument(
        "--mirror",
        action="store_true",
        help="search from GAIT's time-reversed mirror image instead (studio.gaits.mirror; its "
        "ramp-in turns the body the other way): a second start for the lines GAIT's ramp-in "
        "turns away from, to be steered and given to the robot beside GAIT's (snakegait-onboard "
        "run --start); with --steered-worlds give it those lines' --yaw-span, e.g. -15 0 for a "
        "gait whose steering block's start_error is negative",
    )
    search.add_argument("--out", type=Path, required=True, help="gait file to write (.json)")


def _duration(text: str | None, default: float) -> float | Literal["periodic"]:
    if text is None:
        return default
    if text == "periodic":
        return "periodic"
    value = float(text)
    if not value > 0:
        raise ConfigError(f"--duration must be positive or `periodic`, got {text}")
    return value


def _rollout_for(path: Path, robot: RobotDescription) -> Rollout:
    rollout = load_rollout(path)
    if rollout.meta.get("robot") != robot.name:
        raise ConfigError(f"{path} is a {rollout.meta.get('robot')} rollout, not {robot.name}")
    return rollout


def _fit_options(args: argparse.Namespace, rollout: Rollout) -> dict[str, Any]:
    """The pipeline's fit options from ``fit`` / ``distill``'s arguments (one place)."""
    return {
        "form": args.form,
        "k": args.k,
        "harmonic": args.harmonic,
        "signal": args.signal,
        "duration": _duration(args.duration, rollout.episode_duration),
        "name": args.gait_id,
        "rollout_hash": file_hash(args.rollout),
        "command_law": command_law(args.law),
    }


def make_gait(args: argparse.Namespace, robot: RobotDescription) -> tuple[GaitFile, FitSummary]:
    """``fit``: the uncertified gait of the rollout (the pipeline's fit, without certifying)."""
    rollout = _rollout_for(args.rollout, robot)
    return fit_gait(rollout, robot, **_fit_options(args, rollout))


def certify_or_raise(
    gait: GaitFile, robot: RobotDescription, duration: float | None
) -> Certification:
    """Certify ``gait`` (``duration``: a periodic gait's replay span) and print the summary;
    DistillError with the first reasons when it is refused (``certify``, ``steer``, ``retime``)."""
    result = certify(gait, robot, replay_duration=duration)
    print(certification_summary(result))
    if not result.passed:
        raise DistillError(f"{gait.gait_id} not certified: " + "; ".join(result.reasons[:3]))
    return result


def _load_key(path: Path) -> SecretKey:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such key; make one with `snakegait-studio keygen`")
    return load_secret_key(path)


def main_gait(args: argparse.Namespace) -> int:
    if args.command == "fit":
        robot_name = load_rollout(args.rollout).meta.get("robot")
        robot = load_robot(str(robot_name))
        gait, summary = make_gait(args, robot)
        save_gait(gait, args.out)
        print(fit_summary(gait, summary))
        print(f"wrote {args.out} (uncertified: run `snakegait-studio certify {args.out}`)")
    elif args.command == "certify":
        robot = load_robot(args.robot)
        gait = load_gait(args.gait)
        if args.retarget:
            gait = retarget(gait, robot)
        result = certify_or_raise(gait, robot, args.replay_duration)
        save_gait(result.gait, args.gait)
        print(f"certified {args.gait}")
    elif args.command == "keygen":
        key = generate_key()
        secret, public = write_key_pair(key, args.out, args.name)
        print(
            f"key id {key_id_hex(key.key_id)}: secret {secret} (keep it off the robot), "
            f"public {public}"
        )
    elif args.command == "sign":
        gait = load_gait(args.gait)
        if gait.certificate is None:
            raise DistillError(f"{args.gait}: not certified; run `snakegait-studio certify` first")
        signature = sign_gait(args.gait, _load_key(args.key))
        print(f"signed {args.gait} -> {signature}")
    elif args.command == "distill":
        robot = load_robot(args.robot)
        key = _load_key(args.key)
        rollout = _rollout_for(args.rollout, robot)
        distilled = distil(rollout, robot, **_fit_options(args, rollout))
        result = distilled.certification
        print(fit_summary(distilled.gait, distilled.summary))
        print(certification_summary(result))
        if not result.passed:
            reasons = "; ".join(result.reasons[:3])
            raise DistillError(f"{distilled.gait.gait_id} not certified: {reasons}")
        save_gait(distilled.gait, args.out)
        signature = sign_gait(args.out, key)
        print(distill_summary(distilled.gait, distilled.summary, robot, key, signature))
    elif args.command == "search":
        _search(args)
    elif args.command == "tune":
        _tune(args)
    return 0


def _progress(
    command: str, budget: int, what: str = "replays", unit: str = " m"
) -> Callable[[int, float], None]:
    """The progress line of a search: candidates (``what``) so far, the best score, seconds."""
    started = time.monotonic()

    def progress(evaluations: int, best: float) -> None:
        print(
            f"{command}: {evaluations}/{budget} {what}, best score {best:.2f}{unit}, "
            f"{time.monotonic() - started:.0f} s",
            file=sys.stderr,
            flush=True,
        )

    return progress


def _write_found(result: SearchResult | TuneResult, out: Path, extra: str = "") -> None:
    """Say what a search found and write its certified gait, or refuse (nothing written)."""
    print(
        f"start: {result.start.distance:.2f} m along the line, lateral {result.start.lateral:.2f}"
        f" m{'' if result.start.certifiable else ' (would not certify)'}\n"
        f"best:  {result.best.distance:.2f} m, lateral {result.best.lateral:.2f} m after "
        f"{result.evaluations} replays in {result.wall_s:.0f} s" + extra
    )
    if not result.certification.passed:
        reasons = "; ".join(result.certification.reasons[:3])
        raise DistillError(f"the best candidate did not certify: {reasons}")
    save_gait(result.gait, out)
    print(f"wrote {out} (certified; sign it with `snakegait-studio sign`)")


def _tune(args: argparse.Namespace) -> None:
    robot = load_robot(args.robot)
    if args.out.exists():
        raise FileExistsError(f"{args.out} exists; give a new --out")
    result = tune_serpentoid(
        robot,
        budget=args.budget,
        duration=args.duration,
        lateral_limit=args.lateral_limit,
        seed=args.seed,
        progress=_progress("tune", args.budget),
        sigma=args.sigma,
    )
    _write_found(result, args.out, f"\nparameters: {result.params}")


def _search(args: argparse.Namespace) -> None:
    robot = load_robot(args.robot)
    if args.out.exists():
        raise FileExistsError(f"{args.out} exists; give a new --out")
    gait = load_gait(args.gait)
    if args.mirror:
        gait = mirror_image(gait, robot)
        print(f"from the time-reversed mirror image of {args.gait.name}: {gait.gait_id}")
    reference = None
    if args.steered_worlds:
        reference = _reference(gait, args.policy, args.reference_distance, args.duration)
        capsules = f" + {args.capsule_worlds} with capsules" if args.capsule_worlds else ""
        print(
            f"steered scoring: {args.steered_worlds}{capsules} worlds (seed {args.world_seed}, "
            f"lines {args.yaw_span[0]:+g} … {args.yaw_span[1]:+g}°) against "
            f"{reference.distance:.2f} m in {reference.span:g} s ({reference.name or 'given'})"
        )
    settings = SearchSettings(
        budget=args.budget,
        duration=args.duration,
        lateral_limit=args.lateral_limit,
        lateral_weight=args.lateral_weight,
        sigma=args.sigma,
        phase_step=PHASE_STEP if args.phases else 0.0,
        frictions=tuple(args.frictions),
        seed=args.seed,
        workers=args.workers,
        address=args.address,
        steered_worlds=args.steered_worlds,
        world_seed=args.world_seed,
        yaw_span=(float(args.yaw_span[0]), float(args.yaw_span[1])),
        capsule_worlds=args.capsule_worlds,
        block=BlockOptions(
            args.steer_axis, args.steer_u_max, args.steer_taper, args.steer_certified
        ),
        reference=reference,
    )
    steered = settings.steered_worlds > 0  # a steered score is the bar's, not metres
    progress = (
        _progress("search", settings.budget, "candidates", "")
        if steered
        else _progress("search", settings.budget)
    )
    result = search(gait, robot, settings, progress)
    held = result.best.steered
    extra = ""
    if held is not None:
        rows = ", ".join(f"{lateral:.2f} m / {ratio:.3f}" for lateral, ratio in held.rows)
        extra = (
            f"\nsteered in its {len(held.rows)} worlds (lateral / distance over the "
            f"reference's): {rows}; {held.kept} within the bar; steer it next: "
            f"snakegait-studio steer {args.out} --robot {robot.name}"
        )
    _write_found(result, args.out, extra)


def _reference(
    gait: GaitFile, policy: Path | None, distance: float | None, duration: float
) -> Reference:
    """What a steered search measures distance against: ``distance`` m in ``duration`` s, or
    the policy's (``policy``, or GAIT's by its provenance hash)."""
    if distance is not None:
        return Reference(distance, duration)  # refuses one that is not > 0
    found = policy_reference(gait.provenance.policy_hash, policy)
    if found is None:
        raise ConfigError(
            f"no zoo policy has {gait.gait_id}'s policy_hash: give --policy DIR or "
            "--reference-distance M"
        )
    return found


def distill_summary(
    gait: GaitFile,
    summary: FitSummary,
    robot: RobotDescription,
    key: SecretKey,
    signature: Path,
) -> str:
    """The one-screen summary ``distill`` prints."""
    b = gait_bounds(coefficients(gait))
    twist = robot.twist_mask()
    twist_text = f" (twist {b.max_abs_position[twist].max():.3f}, stop ±2π)" if twist.any() else ""
    m = gait.certificate.replay if gait.certificate else None
    rows = [
        ("gait", gait.gait_id),
        ("form", f"{summary.form}, K={summary.k}" + (" harmonic" if summary.harmonic else "")),
        ("fundamental", f"{summary.fundamental_hz:.4f} Hz"),
        (
            "residual RMS",
            f"mean {summary.residual_rms.mean():.4f}, worst {summary.residual_rms.max():.4f} rad",
        ),
        ("ramps", f"in {gait.ramp_in:.1f} s, out {gait.ramp_out:.1f} s"),
        ("duration", f"{gait.duration}" + (" s" if isinstance(gait.duration, float) else "")),
        ("max |φ|", f"{b.max_abs_position.max():.3f} rad" + twist_text),
        ("max |φ̇|", f"{b.max_abs_velocity.max():.3f} rad/s"),
        ("max |φ̈|", f"{b.max_abs_acceleration.max():.2f} rad/s²"),
    ]
    if m is not None:
        rows += [
            ("replay distance", f"{m.distance:.2f} m in {m.duration:.1f} s ({m.speed:.3f} m/s)"),
            ("lateral divergence", f"{m.lateral_divergence:.2f} m"),
            ("peak torque", f"{m.peak_torque:.1f} N·m"),
            ("max tracking error", f"{m.max_tracking_error:.3f} rad"),
            ("guard clamps", f"{m.guard_clamps}"),
        ]
    rows += [("signature", f"{signature} (key id {key_id_hex(key.key_id)})")]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)
