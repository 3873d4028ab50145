"""studio.sim.planned: an open-loop replay planned in advance is the per-cycle one, to the bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.gaitfile import load_gait
from shared.robot import load_robot
from studio.sim import physics as physics_module
from studio.sim import planned
from studio.sim.physics import ModelVariant
from studio.sim.replay import Replay, replay_gait, replay_population

ROOT = Path(__file__).resolve().parents[3]


def _same(got: Replay, want: Replay) -> None:
    for name in ("time", "setpoint", "position", "torque", "chassis_origin"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert list(got.phase) == list(want.phase)
    assert (got.guard_clamps, got.diverged) == (want.guard_clamps, want.diverged)
    assert got.metrics() == want.metrics()


@pytest.mark.parametrize(
    ("path", "robot", "variant"),
    [
        ("gaits/seels-serpentoid.json", "seels", None),
        ("gaits/eels-fourier-k4h.json", "eels", ModelVariant("µ 0.8", friction=0.8)),
        # A variant with other masses, and a gait whose guards clamp (guard_clamps > 0 below).
        ("studio/zoo/gaits/eels-smooth-k4h-cma.json", "eels", ModelVariant("m", mass_scale=1.1)),
    ],
)
def test_a_planned_replay_is_replay_gait_to_the_bit(
    path: str, robot: str, variant: ModelVariant | None
) -> None:
    gait, description = load_gait(ROOT / path), load_robot(robot)
    want = replay_gait(gait, description, duration=3.0, variant=variant, planned=False)
    _same(replay_gait(gait, description, duration=3.0, variant=variant), want)
    assert want.phase.tolist().count("RAMP_OUT") > 0  # the whole schedule was compared


@pytest.mark.parametrize("variant", [None, ModelVariant("gains", kp_scale=0.8, kd_scale=1.3)])
def test_a_planned_replay_on_the_rate_feedforward_is_the_per_cycle_one_to_the_bit(
    variant: ModelVariant | None,
) -> None:
    description = load_robot("eels")
    gait = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json")
    gait = gait.model_copy(update={"schema_version": 2, "command_law": "rate_feedforward"})
    want = replay_gait(gait, description, duration=3.0, variant=variant, planned=False)
    _same(replay_gait(gait, description, duration=3.0, variant=variant), want)
    position = replay_gait(gait.model_copy(update={"command_law": "position"}), description, 3.0)
    assert np.abs(position.position - want.position).max() > 0.01  # another law, another run


def test_a_gait_driven_past_its_guards_counts_the_same_clamps() -> None:
    description = load_robot("seels")
    gait = load_gait(ROOT / "gaits/seels-serpentoid.json")
    fast = gait.model_copy(update={"ramp_in": 0.05, "ramp_out": 0.05})  # ramps too short
    want = replay_gait(fast, description, duration=1.0, planned=False)
    assert want.guard_clamps > 0
    _same(replay_gait(fast, description, duration=1.0), want)


def test_a_population_keeps_its_order_on_worker_processes() -> None:
    description = load_robot("seels")
    gait = load_gait(ROOT / "gaits/seels-serpentoid.json")
    jobs = [(gait, 1.0, ModelVariant(f"µ {mu}", friction=mu)) for mu in (0.6, 1.0, 1.4)]
    alone = [replay_gait(g, description, duration=d, variant=v) for g, d, v in jobs]
    for got, want in zip(replay_population(jobs, description, workers=2), alone, strict=True):
        _same(got, want)
    with pytest.raises(ValueError, match="workers"):
        replay_population(jobs, description, workers=0)


def test_chunked_rollouts_are_one_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """The planned replay steps the physics in ``mujoco.rollout`` calls of a few cycles, each
    from where the last ended: the same run as cycle by cycle."""
    description = load_robot("eels")
    gait = load_gait(ROOT / "studio/zoo/gaits/eels-smooth-k4h-cma.json")
    want = replay_gait(gait, description, duration=1.0, planned=False)
    monkeypatch.setattr(planned, "ROLLOUT_CHUNK", 7)  # 810 cycles: 116 calls, a short last one

    def not_cycle_by_cycle(*args: object) -> None:
        raise AssertionError("a run that did not diverge went cycle by cycle")

    monkeypatch.setattr(planned, "_run_cycles", not_cycle_by_cycle)
    _same(replay_gait(gait, description, duration=1.0), want)


def test_a_run_that_diverges_stops_where_the_per_cycle_one_does(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A joint past the divergence limit (lowered here to one this gait reaches): the rollout
    is run again cycle by cycle from arming and stops at the same cycle, with the same reason,
    the guards counted over the cycles commanded."""
    monkeypatch.setattr(physics_module, "DIVERGED_JOINT_SPEED", 2.0)
    monkeypatch.setattr(planned, "DIVERGED_JOINT_SPEED", 2.0)
    description = load_robot("seels")
    gait = load_gait(ROOT / "gaits/seels-serpentoid.json")
    want = replay_gait(gait, description, duration=3.0, planned=False)
    assert want.diverged is not None and "rad/s" in want.diverged
    assert 10 < len(want.time) < 300  # it stopped inside the ramp-in's few seconds
    _same(replay_gait(gait, description, duration=3.0), want)


def test_a_replay_given_up_is_the_full_runs_first_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """``give_up`` is asked after every ``mujoco.rollout`` call with the run so far (row 0 at
    arming, its error 0): the error and angles the full replay has there.  Once it gives a
    reason the replay ends at that call, row for row the full replay's start; one that never
    does leaves the replay as it was."""
    description = load_robot("seels")
    gait = load_gait(ROOT / "gaits/seels-serpentoid.json")
    full = replay_gait(gait, description, duration=1.0)
    monkeypatch.setattr(planned, "ROLLOUT_CHUNK", 40)
    asked: list[int] = []

    def after_120_cycles(error: np.ndarray, position: np.ndarray) -> str | None:
        rows = len(error)
        np.testing.assert_array_equal(error, np.abs(full.setpoint - full.position)[:rows])
        np.testing.assert_array_equal(position, full.position[:rows])
        asked.append(rows - 1)
        return "enough" if rows - 1 > 120 else None

    cut = replay_gait(gait, description, duration=1.0, give_up=after_120_cycles)
    assert asked == [40, 80, 120, 160] and cut.gave_up == "enough"
    assert len(cut.time) == 161 and list(cut.phase) == list(full.phase[:161])
    for name in ("time", "setpoint", "position", "torque", "chassis_origin"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(full, name)[:161])
    never = replay_gait(gait, description, duration=1.0, give_up=lambda error, position: None)
    _same(never, full)
    assert never.gave_up is None and full.gave_up is None
    # Only planned replays stop short: the per-cycle path runs in full.
    _same(replay_gait(gait, description, 1.0, planned=False, give_up=after_120_cycles), full)
