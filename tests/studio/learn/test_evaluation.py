"""What a training evaluation's draws run on (studio.learn.evaluation.draw_config)."""

from __future__ import annotations

from studio.gaits.pipeline import DEFAULT_K
from studio.learn.config import TrainConfig
from studio.learn.evaluation import draw_config, evaluate_policy
from studio.sim.physics import FRICTION_SPAN
from studio.task import LineFollowConfig
from studio.task.config import RandomisationConfig


def test_draws_take_the_experiments_friction_range() -> None:
    config = LineFollowConfig(
        randomisation=RandomisationConfig(friction_range=(0.55, 0.65)), physics_dt=0.005
    )
    drawn = draw_config(config)
    assert drawn.randomisation.friction_range == (0.55, 0.65)
    assert drawn.randomisation.start_yaw
    assert drawn.physics_dt == config.nominal().physics_dt  # the description's step, not training's


def test_an_experiment_without_friction_draws_gets_the_evaluations_own_range() -> None:
    drawn = draw_config(LineFollowConfig())
    assert drawn.randomisation.friction_range == FRICTION_SPAN


def test_the_distilled_k_is_the_pipelines() -> None:
    assert evaluate_policy.__kwdefaults__["distil_k"] == DEFAULT_K
    assert TrainConfig().distil_k == DEFAULT_K
