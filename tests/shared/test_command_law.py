"""The command law: the velocity set-point each cycle's frames carry."""

from __future__ import annotations

import numpy as np
import pytest

from shared.command_law import velocity_setpoints


def test_the_position_law_sends_no_velocity() -> None:
    setpoints = np.array([[0.1, -0.2], [0.3, 0.0]])
    np.testing.assert_array_equal(velocity_setpoints("position", [5.0, 5.0], setpoints, 0.01), 0.0)


def test_the_rate_feedforward_is_the_backward_difference_from_the_cycle_before() -> None:
    setpoints = np.array([[0.1, -0.2], [0.3, 0.0], [0.3, 0.1]])
    v = velocity_setpoints("rate_feedforward", [0.0, 0.0], setpoints, 0.01)
    np.testing.assert_allclose(v, [[10.0, -20.0], [20.0, 20.0], [0.0, 10.0]])


def test_one_cycle_at_a_time_gives_the_same_floats_as_the_whole_run() -> None:
    rng = np.random.default_rng(0)
    setpoints = rng.normal(size=(50, 4))
    whole = velocity_setpoints("rate_feedforward", np.zeros(4), setpoints, 0.01)
    previous = np.zeros(4)
    for k, row in enumerate(setpoints):
        one = velocity_setpoints("rate_feedforward", previous, row[None], 0.01)[0]
        np.testing.assert_array_equal(one, whole[k])
        previous = row


@pytest.mark.parametrize(
    ("law", "dt", "message"), [("torque", 0.01, "law"), ("position", 0.0, "period")]
)
def test_bad_laws_and_periods_are_refused(law: str, dt: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        velocity_setpoints(law, [0.0], [[0.0]], dt)  # type: ignore[arg-type]
