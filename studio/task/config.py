"""Settings of the line-following task: rates, actions, termination, and its reward (C1..C5),
shaping, observation and randomisation tables.

Defaults are the values committed for both robots; a TOML file's ``[env]`` table and its
``[env.reward]``, ``[env.shaping]``, ``[env.observation]`` and ``[env.randomisation]`` tables
override any of them (``LineFollowConfig.from_toml``).  Units are in the names or comments.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

from studio.errors import ConfigError
from studio.sim.replay import LINE_YAW_OFFSET

# s over which a scripted run of a gait blends in from the resting pose (the hand-made gait's
# `rollout handmade`, the warm start's demonstrations, the residual env's base): the one default.
# Not the onboard schedule's RAMP_IN, which is a phase.
SCRIPTED_RAMP = 4.0


def check_choices(settings: Any, table: str = "") -> None:
    """Every field of the dataclass ``settings`` typed ``Literal[...]`` holds one of its values:
    the one check of the studio's mode settings.  Raises ValueError naming the field (after
    ``table``, the name of the table that holds it, if given)."""
    for name, hint in get_type_hints(type(settings)).items():
        if get_origin(hint) is Literal:
            choices = get_args(hint)
            value = getattr(settings, name)
            if value not in choices:
                allowed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}"
                raise ConfigError(
                    f"{table}{'.' if table else ''}{name} is {allowed}, got {value!r}"
                )


@dataclass(frozen=True)
class RewardConfig:
    """The paper's reward (eq. 5-6): progress, and the weights C1..C5 of its terms."""

    progress_weight: float = 1.0  # per (m/s) of progress towards G_end
    c1_safety: float = 0.1  # C1: weight of exp(-d²/C2)
    c2_safety_width: float = 1.0  # C2, m²
    c3_action: float = 0.05  # C3: weight of the mean squared action
    c4_heading: float = 0.1  # C4: weight of exp(-ψ²/C5)
    c5_heading_width: float = 0.25  # C5, rad²


@dataclass(frozen=True)
class ShapingConfig:
    """Reward shaping beyond the paper, and the ends it puts to an episode (0 / false = off: the
    paper's reward)."""

    c6_contact: float = 0.0  # per missing link below min_contacts links touching the ground
    min_contacts: int = 2
    c7_height: float = 0.0  # per metre the highest link centre rises above height_limit
    height_limit: float = 0.25  # m
    c8_roll: float = 0.0  # per rad/s of virtual-chassis roll about its long axis
    c9_torque: float = 0.0  # weight of the mean squared torque / torque limit
    c10_tracking: float = 0.0  # per rad the step's largest tracking error exceeds tracking_free
    tracking_free: float = 0.25  # rad of |set-point - measured| that costs nothing
    # Per unit share of the step's joint-cycles whose set-point the rate-limit (or envelope)
    # guard clamped: a gait driven at the rate limit cannot be distilled into sines that
    # certify (they must stay inside it), so this keeps the policy's motion inside it too.
    c11_clamp: float = 0.0
    # legged_gym's action_rate / Isaac Lab's action_rate_l2: -c12 mean((a_t - a_{t-1})²) on the
    # normalised actions; and a set-point acceleration penalty, -c13 mean((u_t - 2u_{t-1} +
    # u_{t-2})²) on the executed set-points / action range (dof_acc's role, on what is commanded).
    c12_action_rate: float = 0.0
    c13_setpoint_acc: float = 0.0
    # End the episode where the onboard executor would FAULT on tracking error (its own guard,
    # its limit and cycle count, watched every command cycle): such a gait cannot run.
    terminate_on_tracking_fault: bool = False
    # Reward on the step that faults (≤ 0).  Ending an episode costs nothing by itself, so
    # without it a policy whose steps earn less than nothing learns to fault at once.
    tracking_fault_penalty: float = 0.0

    def __post_init__(self) -> None:
        if self.c12_action_rate < 0 or self.c13_setpoint_acc < 0:
            raise ConfigError("c12_action_rate and c13_setpoint_acc must be ≥ 0")


@dataclass(frozen=True)
class ObservationConfig:
    """What the policy observes, and its scales."""

    # "state": the paper's (eq. 7, the table in ``studio.task.line_follow``).  "clock": only
    # sin, cos of a clock at ``clock_hz`` that starts at 0 on reset.  The policy is then a
    # function of the phase alone, so its motion is periodic by construction, at harmonics of
    # clock_hz: a gait, which the fit carries whole.  It cannot steer by feedback,
    # so only a gait that is straight by itself keeps to the line.  Actions stay set-points.
    mode: Literal["state", "clock"] = "state"
    clock_hz: float = 0.5
    # Observe d_t signed (+ left of the line) instead of as a distance: with a distance alone
    # the policy cannot tell which way to steer back (reward and termination are unchanged).
    signed_lateral: bool = False
    psi_rate_scale: float = 2.0  # rad/s that maps to 1
    clip: float = 10.0  # every observed number is clipped to ±clip

    def __post_init__(self) -> None:
        check_choices(self, "observation")
        if not self.clock_hz > 0:
            raise ConfigError(f"clock_hz must be positive, got {self.clock_hz}")


@dataclass(frozen=True)
class RandomisationConfig:
    """Domain randomisation per episode (off by default)."""

    start_yaw: bool = False  # uniform in [-π, π); the line turns with the robot
    friction_range: tuple[float, float] | None = None  # µ drawn uniformly per episode


# The tables of ``[env]`` that group its settings: ``[env.reward]`` and the others.
GROUPS: dict[str, type] = {
    "reward": RewardConfig,
    "shaping": ShapingConfig,
    "observation": ObservationConfig,
    "randomisation": RandomisationConfig,
}
# Until 2026-12-21 ``[env]`` was one flat table (the zoo's run folders are): each old name and
# where it lives now, (table, setting).  Read as before; a run folder written since is grouped.
# Three settings had another name there; the rest kept theirs.
FLAT_RENAMED = {
    "mode": "observation",
    "clip": "observation_clip",
    "start_yaw": "randomize_start_yaw",
}
FLAT_NAMES: dict[str, tuple[str, str]] = {
    FLAT_RENAMED.get(f.name, f.name): (group, f.name)
    for group, kind in GROUPS.items()
    for f in fields(kind)
}


@dataclass(frozen=True)
class LineFollowConfig:
    """The ``[env]`` table: the task, its rates and actions here; its reward, shaping,
    observation and randomisation in the tables of those names (``[env.reward]`` …)."""

    # --- rates -----------------------------------------------------------------------------
    policy_rate_hz: float = 20.0  # one env step = 50 ms, so 600 steps = 30 s
    # Hz of guards + set-points: the robot's [control] command_rate_hz, the only rate its executor
    # runs at (None, the default, is that rate; a number must equal it, as a run folder's says).
    command_rate_hz: float | None = None
    max_steps: int = 600  # truncation: 30 s at 20 Hz

    # --- task ------------------------------------------------------------------------------
    goal_distance: float = 20.0  # m from G_start to G_end along the line
    heading_axis: int = 1  # chassis axis that should lie along the line (1: sidewinding)
    line_yaw_offset: float = LINE_YAW_OFFSET  # rad: line direction from the initial body axis
    corridor: float = 2.0  # m: d_t beyond this terminates the episode

    # --- actions ---------------------------------------------------------------------------
    bend_action_range: float = 1.4  # rad reached by action ±1 on a bend joint
    twist_action_range: float = math.pi  # rad reached by action ±1 on a twist joint (not ±2π)
    # How a policy step's set-point is held over its command cycles: "zero" (the paper: held
    # constant) or "linear" (first-order hold: the target moves linearly from the previous
    # step's set-point to this one's, so the actuators are not sent 20 Hz steps).
    setpoint_hold: Literal["zero", "linear"] = "zero"
    # "absolute": the paper's formulation, the action is the joint set-points.  "residual" (a
    # structured option, reported apart): the set-points are the robot's hand-made sidewinder
    # (``studio.task.handmade``, blended in from rest over ``base_ramp`` s) plus action ×
    # ``residual_range`` rad, and the observation gains the base gait's phase (sin, cos).
    action_mode: Literal["absolute", "residual"] = "absolute"
    residual_range: float = 0.3  # rad reached by action ±1 in residual mode
    # s; with the clock observation, the blend of its set-points from rest
    base_ramp: float = SCRIPTED_RAMP

    # --- smoothness a formula can follow (0 / false = off: the paper's formulation as is) ---------
    # First-order low-pass on the set-point target, cutoff Hz: u_t = u_{t-1} + α (target - u_{t-1}),
    # α = 1 - exp(-2π f_c Δt).  A vibration above the cutoff is attenuated before any guard sees it.
    action_filter_hz: float = 0.0
    # The set-point's change over one policy step bounded by rate_share × the joint's set-point
    # rate limit × Δt before the guards (with the linear hold: every command cycle's rate inside
    # that share), so a change the rate-limit guard would clamp cannot be commanded at all.
    rate_bound: bool = False
    rate_share: float = 0.9

    # --- training physics ------------------------------------------------------------------
    # s per MuJoCo step for training (0: the robot description's, the truth).  Certification,
    # replay, evaluation and the demo always run at the description's step.
    physics_dt: float = 0.0

    # --- the grouped tables ----------------------------------------------------------------
    reward: RewardConfig = RewardConfig()
    shaping: ShapingConfig = ShapingConfig()
    observation: ObservationConfig = ObservationConfig()
    randomisation: RandomisationConfig = RandomisationConfig()

    def __post_init__(self) -> None:
        if self.policy_rate_hz <= 0:
            raise ConfigError(f"policy_rate_hz must be positive, got {self.policy_rate_hz}")
        # Whether the robot's command rate is a whole multiple of it: LineFollowEnv checks.
        check_choices(self)
        if not (self.residual_range > 0 and self.base_ramp >= 0):
            raise ConfigError("residual_range must be positive and base_ramp not negative")
        if self.heading_axis not in (0, 1, 2):
            raise ConfigError("heading_axis is 0, 1 or 2")
        if self.action_filter_hz < 0 or not 0 < self.rate_share <= 1:
            raise ConfigError("action_filter_hz must be ≥ 0 Hz and rate_share within (0, 1]")
        if self.physics_dt < 0:
            raise ConfigError(f"physics_dt must be ≥ 0, got {self.physics_dt}")
        if self.corridor <= 0 or self.goal_distance <= 0 or self.max_steps < 1:
            raise ConfigError("corridor, goal_distance and max_steps must be positive")
        for group, kind in GROUPS.items():
            if not isinstance(getattr(self, group), kind):
                raise ConfigError(f"{group} must be a {kind.__name__}")

    def nominal(self) -> LineFollowConfig:
        """This env on the robot description's own model: its physics step (a coarser training
        step is for training only), its friction, the start pose on the line — no draws."""
        return replace(self, physics_dt=0.0, randomisation=RandomisationConfig())

    @property
    def policy_dt(self) -> float:
        """Seconds per env step."""
        return 1.0 / self.policy_rate_hz

    @property
    def filter_alpha(self) -> float:
        """The low-pass's gain per policy step (1: no filter)."""
        if self.action_filter_hz <= 0:
            return 1.0
        return 1.0 - math.exp(-2 * math.pi * self.action_filter_hz * self.policy_dt)

    @property
    def shapes_setpoints(self) -> bool:
        """Whether the executed set-point is a state of its own (filter or rate bound on)."""
        return self.action_filter_hz > 0 or self.rate_bound

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> LineFollowConfig:
        """An ``[env]`` table as TOML reads it: its own settings and the grouped tables
        (``reward = {...}`` …), or the flat names of before the grouping (:data:`FLAT_NAMES`).
        Raises ConfigError naming unknown settings, or one given twice."""
        values = grouped(values)
        top = {f.name for f in fields(cls)} - set(GROUPS)
        unknown = sorted(set(values) - top - set(GROUPS))
        for group, kind in GROUPS.items():
            known = {f.name for f in fields(kind)}
            unknown += sorted(f"{group}.{k}" for k in set(values.get(group, {})) - known)
        if unknown:
            raise ConfigError(f"unknown env settings: {', '.join(unknown)}")
        tables = {g: dict(values.get(g, {})) for g in GROUPS}
        friction = tables["randomisation"].get("friction_range")
        if friction is not None:
            tables["randomisation"]["friction_range"] = tuple(friction)
        own = {k: v for k, v in values.items() if k in top}
        groups = {g: replace(kind(), **tables[g]) for g, kind in GROUPS.items()}
        return replace(cls(), **own, **groups)

    @classmethod
    def from_toml(cls, path: str | Path, robot: str | None = None) -> LineFollowConfig:
        """The ``[env]`` table of a config file for ``robot`` (:func:`read_config`)."""
        return cls.from_mapping(read_config(path, robot).get("env", {}))


def grouped(values: dict[str, Any]) -> dict[str, Any]:
    """An ``[env]`` table with its flat names of before the grouping (:data:`FLAT_NAMES`) moved
    into their tables; nothing else checked.  Raises ConfigError on a group that is not a table
    and on a setting given both ways."""
    out: dict[str, Any] = {}
    flat = []
    for key, value in values.items():
        if key in GROUPS and isinstance(value, dict):
            out[key] = dict(value)
        elif key in FLAT_NAMES:
            flat.append((key, value))
        elif key in GROUPS:
            raise ConfigError(f"env setting {key} is a table ([env.{key}]), got {value!r}")
        else:
            out[key] = value
    for key, value in flat:
        group, name = FLAT_NAMES[key]
        table = out.setdefault(group, {})
        if name in table:
            raise ConfigError(f"env setting {key} given twice: flat and as {group}.{name}")
        table[name] = value
    return out


TABLES = ("env", "ppo", "train")


def read_config(path: str | Path, robot: str | None = None) -> dict[str, dict[str, Any]]:
    """The tables of a config file, resolved for ``robot`` — the one reader of the studio's
    configs (``studio/configs/EXPERIMENT.toml`` and a run's own ``config.toml``).

    A config is named by its experiment and serves every robot, as rl-baselines3-zoo keys its
    hyperparameters by env id: ``[env]``, ``[ppo]`` and ``[train]`` are the settings, and a
    ``[robots.NAME.env]`` / ``.ppo`` / ``.train`` table overrides them for robot NAME (e.g. the
    policy a fine-tuning stage starts from).  ``[experiment] robots = ["eels"]`` says the
    experiment exists for those robots only.  Raises ConfigError on a file that is not TOML, on
    unknown tables, on a robot the experiment is not for, and on per-robot tables when no robot
    is given.
    """
    with Path(path).open("rb") as handle:
        try:
            data = tomllib.load(handle)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not a TOML config: {exc}") from exc
    unknown = sorted(set(data) - {*TABLES, "robots", "experiment"})
    if unknown:
        raise ConfigError(f"{path}: unknown tables {', '.join(unknown)}")
    tables: dict[str, dict[str, Any]] = {t: dict(data.get(t, {})) for t in TABLES}
    overrides = data.get("robots", {})
    only = data.get("experiment", {}).get("robots")
    if robot is None:
        if overrides:
            raise ConfigError(f"{path} has settings per robot: name the robot")
        return tables
    if only is not None and robot not in only:
        raise ConfigError(f"{path} is an experiment for {', '.join(only)} only, not {robot}")
    extra = overrides.get(robot, {})
    stray = sorted(set(extra) - set(TABLES))
    if stray:
        raise ConfigError(f"{path}: unknown tables robots.{robot}.{', '.join(stray)}")
    for table in TABLES:
        over = extra.get(table, {})
        if table == "env":  # both layers grouped first, so a flat name overrides its table's
            tables[table], over = grouped(tables[table]), grouped(over)
        tables[table] = _merged(tables[table], over)
    return tables


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s settings on top, table by table."""
    out = dict(base)
    for key, value in over.items():
        below = out.get(key)
        out[key] = (
            _merged(below, value) if isinstance(below, dict) and isinstance(value, dict) else value
        )
    return out
