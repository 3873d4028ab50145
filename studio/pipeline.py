"""The one place where a rollout becomes a certified gait: fit → gait file → certify.

The CLI's ``distill``, the demo and training's evaluations call :func:`distil`; signing is the
caller's (it needs a secret key).  Gait ids name the form: ``ROBOT-fourier-k4h`` (harmonics of
one fundamental), ``ROBOT-fourier-k8`` (independent frequencies), ``ROBOT-serpentoid``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from shared.gaitfile import GaitFile
from shared.robot import RobotDescription
from studio.certify import Certification, certify
from studio.distill import FitSummary, Form, Projection, Signal, fit_rollout, gait_from_fit
from studio.rollout import Rollout


@dataclass(frozen=True)
class Distilled:
    gait: GaitFile  # certified when ``certification.passed``
    certification: Certification
    summary: FitSummary


def gait_id(robot: RobotDescription, form: Form, k: int, harmonic: bool) -> str:
    """The default id of a distilled gait (see the module docstring)."""
    if form == "serpentoid":
        return f"{robot.name}-serpentoid"
    return f"{robot.name}-fourier-k{k}{'h' if harmonic else ''}"


def distil(
    rollout: Rollout,
    robot: RobotDescription,
    *,
    form: Form = "fourier",
    k: int = 4,
    harmonic: bool = True,
    signal: Signal = "setpoint",
    duration: float | Literal["periodic"] | None = None,
    replay_duration: float | None = None,
    name: str | None = None,
    rollout_hash: str | None = None,
    projection: Projection = "scale",
) -> Distilled:
    """Fit ``rollout`` and certify the gait.  ``duration`` (s of RUNNING, or ``"periodic"``)
    defaults to the rollout's episode; the replay runs ``replay_duration`` s (default: the
    gait's duration, or the episode's for a periodic gait).  Raises ValueError on a rollout
    that is not ``robot``'s or a K outside 1..256."""
    if form == "fourier" and not 1 <= k <= 256:
        raise ValueError(f"K is 1..256, got {k}")
    episode = float(rollout.meta.get("episode_duration", 30.0))
    span = episode if duration is None else duration
    fit, summary = fit_rollout(rollout, robot, form, k, harmonic, signal, projection)
    gait = gait_from_fit(
        fit,
        summary,
        robot,
        name or gait_id(robot, form, k, harmonic),
        span,
        rollout,
        rollout_hash=rollout_hash,
    )
    if replay_duration is None:
        replay_duration = span if isinstance(span, float) else episode
    result = certify(gait, robot, replay_duration=replay_duration)
    return Distilled(result.gait, result, summary)
