"""The task's settings: a TOML ``[env]`` table over the committed defaults, refusals named, the
nominal model's env, and the low-pass gain each setting implies."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

import pytest

from studio.errors import ConfigError
from studio.task.config import LineFollowConfig, check_choices


def test_a_mapping_overrides_only_what_it_names() -> None:
    config = LineFollowConfig.from_mapping(
        {"corridor": 3.5, "friction_range": [0.7, 1.3], "setpoint_hold": "linear"}
    )
    assert config.corridor == 3.5 and config.setpoint_hold == "linear"
    assert config.friction_range == (0.7, 1.3)  # a TOML array becomes the field's tuple
    defaults = LineFollowConfig()
    untouched = {f.name for f in fields(LineFollowConfig)} - {
        "corridor",
        "friction_range",
        "setpoint_hold",
    }
    assert all(getattr(config, name) == getattr(defaults, name) for name in untouched)


def test_unknown_settings_are_refused_by_name() -> None:
    with pytest.raises(ConfigError, match="unknown env settings: c99_bonus, corridoor"):
        LineFollowConfig.from_mapping({"corridoor": 3.0, "c99_bonus": 1.0})


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"setpoint_hold": "cubic"}, "setpoint_hold is 'zero' or 'linear', got 'cubic'"),
        ({"observation": "pixels"}, "observation is 'state' or 'clock'"),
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
    trained = LineFollowConfig(
        physics_dt=0.005, friction_range=(0.8, 1.2), randomize_start_yaw=True, corridor=4.0
    )
    nominal = trained.nominal()
    assert nominal.physics_dt == 0.0 and nominal.friction_range is None
    assert not nominal.randomize_start_yaw
    assert replace(
        nominal, physics_dt=0.005, friction_range=(0.8, 1.2), randomize_start_yaw=True
    ) == (trained)  # nothing else moved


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
    assert config.max_steps == 200 and config.observation == "clock"
    path.write_text("[env\nmax_steps = 200\n")
    with pytest.raises(ConfigError, match=f"{path.name}: not a TOML config"):
        LineFollowConfig.from_toml(path)
