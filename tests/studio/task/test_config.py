"""The task's settings: a TOML ``[env]`` table over the committed defaults, refusals named, the
nominal model's env, and the low-pass gain each setting implies."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

import pytest

from studio.errors import ConfigError
from studio.task.config import (
    FLAT_NAMES,
    GROUPS,
    LineFollowConfig,
    ObservationConfig,
    RandomisationConfig,
    RewardConfig,
    ShapingConfig,
    check_choices,
)


def test_a_mapping_overrides_only_what_it_names() -> None:
    config = LineFollowConfig.from_mapping(
        {"corridor": 3.5, "friction_range": [0.7, 1.3], "setpoint_hold": "linear"}
    )
    assert config.corridor == 3.5 and config.setpoint_hold == "linear"
    # a TOML array becomes the field's tuple, in its table
    assert config.randomisation == RandomisationConfig(friction_range=(0.7, 1.3))
    defaults = LineFollowConfig()
    untouched = {f.name for f in fields(LineFollowConfig)} - {
        "corridor",
        "randomisation",
        "setpoint_hold",
    }
    assert all(getattr(config, name) == getattr(defaults, name) for name in untouched)


def test_the_grouped_tables_and_the_flat_names_of_before_load_the_same() -> None:
    """``[env.reward]`` … and the one flat ``[env]`` of the zoo's run folders are one config."""
    grouped = {
        "corridor": 3.0,
        "reward": {"c1_safety": 0.7},
        "shaping": {"c8_roll": 0.2, "terminate_on_tracking_fault": True},
        "observation": {"mode": "clock", "clock_hz": 0.25, "clip": 5.0},
        "randomisation": {"start_yaw": True, "friction_range": [0.9, 1.1]},
    }
    flat = {
        "corridor": 3.0,
        "c1_safety": 0.7,
        "c8_roll": 0.2,
        "terminate_on_tracking_fault": True,
        "observation": "clock",
        "clock_hz": 0.25,
        "observation_clip": 5.0,
        "randomize_start_yaw": True,
        "friction_range": [0.9, 1.1],
    }
    config = LineFollowConfig.from_mapping(grouped)
    assert config == LineFollowConfig.from_mapping(flat)
    assert config == LineFollowConfig(
        corridor=3.0,
        reward=RewardConfig(c1_safety=0.7),
        shaping=ShapingConfig(c8_roll=0.2, terminate_on_tracking_fault=True),
        observation=ObservationConfig(mode="clock", clock_hz=0.25, clip=5.0),
        randomisation=RandomisationConfig(start_yaw=True, friction_range=(0.9, 1.1)),
    )
    # every setting of every table has one flat name, and no flat name is a top-level setting
    settings = {(group, f.name) for group, kind in GROUPS.items() for f in fields(kind)}
    assert sorted(FLAT_NAMES.values()) == sorted(settings)
    top = {f.name for f in fields(LineFollowConfig)} - set(GROUPS)
    assert not top & set(FLAT_NAMES)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"reward": {"c99": 1.0}}, "unknown env settings: reward.c99"),
        ({"c1_safety": 1.0, "reward": {"c1_safety": 2.0}}, "c1_safety given twice"),
        ({"reward": 1.0}, r"reward is a table \(\[env.reward\]\)"),
        ({"shaping": {"c12_action_rate": -1.0}}, "c12_action_rate and c13_setpoint_acc"),
    ],
)
def test_the_tables_refusals_name_the_setting(values: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        LineFollowConfig.from_mapping(values)


def test_a_robots_table_overrides_one_setting_of_a_group_and_keeps_the_rest(tmp_path: Path) -> None:
    path = tmp_path / "experiment.toml"
    path.write_text(
        "[env]\ncorridor = 2.0\n[env.reward]\nc1_safety = 1.0\nc3_action = 0.2\n"
        "[robots.seels.env.reward]\nc1_safety = 0.5\n"
        "[robots.eels.env]\nc3_action = 0.3\n"  # a flat name overrides its table's setting too
    )
    seels = LineFollowConfig.from_toml(path, "seels").reward
    eels = LineFollowConfig.from_toml(path, "eels").reward
    assert (seels.c1_safety, seels.c3_action) == (0.5, 0.2)
    assert (eels.c1_safety, eels.c3_action) == (1.0, 0.3)


def test_unknown_settings_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="unknown env settings: c99_bonus, corridoor"):
        LineFollowConfig.from_mapping({"corridoor": 3.0, "c99_bonus": 1.0})


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"setpoint_hold": "cubic"}, "setpoint_hold is 'zero' or 'linear', got 'cubic'"),
        ({"observation": "pixels"}, "observation.mode is 'state' or 'clock'"),
        ({"policy_rate_hz": 0.0}, "policy_rate_hz must be positive"),
        ({"heading_axis": 3}, "heading_axis is 0, 1 or 2"),
        ({"rate_share": 0.0}, "rate_share within"),
        ({"physics_dt": -0.001}, "physics_dt must be"),
        ({"corridor": 0.0}, "corridor, goal_distance and max_steps"),
        ({"clock_hz": 0.0}, "clock_hz must be positive"),
    ],
)
def test_bad_values_are_refused_with_the_field(values: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        LineFollowConfig.from_mapping(values)


def test_check_choices_reads_the_literal_types_of_any_settings_dataclass() -> None:
    check_choices(LineFollowConfig())  # the defaults are choices
    broken = object.__new__(LineFollowConfig)  # past __post_init__, as a hand edit would be
    for f in fields(LineFollowConfig):
        object.__setattr__(broken, f.name, getattr(LineFollowConfig(), f.name))
    object.__setattr__(broken, "action_mode", "relative")
    with pytest.raises(ConfigError, match="action_mode is 'absolute' or 'residual'"):
        check_choices(broken)


def test_the_nominal_env_drops_every_draw_and_the_training_step() -> None:
    draws = RandomisationConfig(start_yaw=True, friction_range=(0.8, 1.2))
    trained = LineFollowConfig(physics_dt=0.005, randomisation=draws, corridor=4.0)
    nominal = trained.nominal()
    assert nominal.physics_dt == 0.0 and nominal.randomisation.friction_range is None
    assert not nominal.randomisation.start_yaw
    assert replace(nominal, physics_dt=0.005, randomisation=draws) == trained  # nothing else moved


def test_the_low_pass_gain_is_the_first_order_discretisation() -> None:
    assert LineFollowConfig().filter_alpha == 1.0 and not LineFollowConfig().shapes_setpoints
    config = LineFollowConfig(action_filter_hz=2.0, policy_rate_hz=20.0)
    assert config.filter_alpha == pytest.approx(1.0 - math.exp(-2 * math.pi * 2.0 / 20.0))
    assert config.shapes_setpoints and LineFollowConfig(rate_bound=True).shapes_setpoints
    assert config.policy_dt == pytest.approx(0.05)


def test_a_toml_file_env_table_loads_and_its_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "run.toml"
    path.write_text('[env]\nmax_steps = 200\nobservation = "clock"\n[ppo]\nn_steps = 64\n')
    config = LineFollowConfig.from_toml(path)
    assert config.max_steps == 200 and config.observation.mode == "clock"
    path.write_text("[env\nmax_steps = 200\n")
    with pytest.raises(ConfigError, match=f"{path.name}: not a TOML config"):
        LineFollowConfig.from_toml(path)
