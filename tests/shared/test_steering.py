"""shared.steering: the taper's set-points, the input shaper's limits, and the proved bounds
holding for every admissible steering input (1,000 random u(t) per shape)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared.gaiteval import coefficients, evaluate, gait_bounds
from shared.gaitfile import GaitFile, Steering, load_gait
from shared.robot import load_robot
from shared.steering import (
    InputShaper,
    TaperShape,
    envelope_bounds,
    steered_bounds,
    symmetric_bend_taper,
    wrap_angle,
)

REPO = Path(__file__).resolve().parents[2]
GAIT = REPO / "studio/zoo/gaits/eels-smooth-k4h-cma.json"


def _block(
    positive: np.ndarray, negative: np.ndarray, offset: np.ndarray | None = None, **limits: float
) -> Steering:
    values = {"u_max": 0.3, "u_rate_max": 0.1, "u_accel_max": 0.2} | limits
    offsets = np.zeros_like(positive) if offset is None else offset
    return Steering(
        shape="mixed",
        offset_taper=tuple(float(x) for x in offsets),
        taper_positive=tuple(float(x) for x in positive),
        taper_negative=tuple(float(x) for x in negative),
        kp=1.0,
        ki=0.1,
        period=1.0,
        travel_angle=0.0,
        line_heading=0.0,
        **values,
    )


def _shapes(kinds: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    s = symmetric_bend_taper(kinds)
    bends = np.array([kind == "bend" for kind in kinds], dtype=float)
    zeros = np.zeros(len(kinds))
    return {
        "symmetric": (s, s, zeros),
        "shrink": (np.minimum(s, 0.0), np.maximum(s, 0.0), zeros),
        "offset": (zeros, zeros, bends),
        "mixed": (np.minimum(s, 0.0), np.maximum(s, 0.0), 0.3 * bends),
    }


def test_symmetric_taper_runs_head_to_tail_on_the_bends_only() -> None:
    robot = load_robot("eels")
    kinds = [j.kind for j in robot.joints]
    taper = symmetric_bend_taper(kinds)
    bends = taper[[k == "bend" for k in kinds]]
    assert bends[0] == -1.0 and bends[-1] == 1.0 and np.all(np.diff(bends) > 0)
    assert np.all(taper[[k == "twist" for k in kinds]] == 0.0)
    assert np.all(symmetric_bend_taper(["bend"]) == 0.0)


def test_targets_are_the_taper_and_its_exact_derivative() -> None:
    rng = np.random.default_rng(0)
    p, m = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    o = rng.uniform(-1, 1, 6)
    shape = TaperShape(p, m, o)
    offset = rng.uniform(-0.5, 0.5, 6)
    phi0 = lambda t: offset + np.sin(3.0 * t + np.arange(6))  # noqa: E731
    dphi0 = lambda t: 3.0 * np.cos(3.0 * t + np.arange(6))  # noqa: E731
    u = lambda t: 0.2 + 0.05 * t  # noqa: E731 - positive: one branch of the taper
    t, h = 0.7, 1e-6
    got, rate = shape.targets(phi0(t), dphi0(t), offset, u(t), 0.05)
    assert np.allclose(got, offset + u(t) * o + (1 + u(t) * p) * (phi0(t) - offset))
    ahead, _ = shape.targets(phi0(t + h), dphi0(t + h), offset, u(t + h), 0.05)
    behind, _ = shape.targets(phi0(t - h), dphi0(t - h), offset, u(t - h), 0.05)
    assert np.allclose(rate, (ahead - behind) / (2 * h), atol=1e-6)
    negative, _ = shape.targets(phi0(t), dphi0(t), offset, -0.2, 0.0)
    assert np.allclose(negative, offset - 0.2 * o + (1 - 0.2 * m) * (phi0(t) - offset))


def test_shaper_keeps_every_limit_and_settles_on_the_request() -> None:
    rng = np.random.default_rng(1)
    dt = 0.01
    for _ in range(100):
        shaper = InputShaper(0.3, 0.1, 0.2)
        u_prev, rate_prev, request = 0.0, 0.0, 0.0
        for _ in range(2000):
            if rng.random() < 0.01:
                request = float(rng.uniform(-0.6, 0.6))
            u, _ = shaper.step(request, dt)
            rate = (u - u_prev) / dt
            assert abs(u) <= 0.3 + 1e-12
            assert abs(rate) <= 0.1 + 1e-9
            assert abs(rate - rate_prev) <= 0.2 * dt + 1e-9
            u_prev, rate_prev = u, rate
    shaper = InputShaper(0.3, 0.1, 0.2)
    for _ in range(1000):
        shaper.step(0.1, dt)
    assert shaper.u == pytest.approx(0.1, abs=1e-6) and abs(shaper.u_dot) < 1e-9


def _random_inputs(rng: np.random.Generator, block: Steering, steps: int, dt: float) -> np.ndarray:
    shaper = InputShaper.of(block)
    out = np.empty(steps)
    request = 0.0
    switch = rng.uniform(0.002, 0.05)  # how often this draw changes its mind
    for k in range(steps):
        if rng.random() < switch:
            request = float(rng.choice([-1.0, 1.0, rng.uniform(-1, 1)]) * block.u_max * 1.5)
        out[k], _ = shaper.step(request, dt)
    return out


@pytest.mark.parametrize("shape", ["symmetric", "shrink", "offset", "mixed"])
def test_bounds_hold_for_a_thousand_admissible_inputs(shape: str) -> None:
    robot = load_robot("eels")
    gait = load_gait(GAIT)
    c = coefficients(gait)
    positive, negative, offsets = _shapes([j.kind for j in robot.joints])[shape]
    block = _block(positive, negative, offsets)
    dt = 1.0 / robot.control.command_rate_hz
    bounds = steered_bounds(gait_bounds(c), c.offset, block, dt)
    rng = np.random.default_rng(2)
    steps = 600
    worst = np.zeros(4)
    for draw in range(1000):
        start = rng.uniform(0, 50)
        t = start + dt * np.arange(steps)
        u = _random_inputs(rng, block, steps, dt)
        phi, _ = evaluate(c, t)
        taper = np.where(u[:, None] >= 0, positive, negative)
        steered = c.offset + u[:, None] * offsets + (1 + u[:, None] * taper) * (phi - c.offset)
        rate = np.diff(steered, axis=0) / dt
        accel = np.diff(steered, 2, axis=0) / dt**2
        assert np.all(steered >= bounds.lowest - 1e-9), draw
        assert np.all(steered <= bounds.highest + 1e-9), draw
        assert np.all(np.abs(rate) <= bounds.max_abs_velocity + 1e-9), draw
        assert np.all(np.abs(accel) <= bounds.max_abs_acceleration + 1e-6), draw
        worst = np.maximum(
            worst,
            [
                np.max(np.abs(steered) / np.maximum(bounds.max_abs_position, 1e-12)),
                np.max(np.abs(rate) / np.maximum(bounds.max_abs_velocity, 1e-12)),
                np.max(np.abs(accel) / np.maximum(bounds.max_abs_acceleration, 1e-12)),
                np.abs(u).max() / block.u_max,
            ],
        )
    # The draws reach full authority and come near the position and rate bounds (the bounds
    # are not loose for nothing), and never beyond any.
    assert worst[3] > 0.99 and worst[0] > 0.9 and worst[1] > 0.8


def test_a_steered_gait_claims_the_steered_bounds() -> None:
    robot = load_robot("eels")
    gait = load_gait(GAIT)
    positive, negative, _ = _shapes([j.kind for j in robot.joints])["symmetric"]
    steered = GaitFile.model_validate(
        gait.model_dump() | {"schema_version": 2, "steering": _block(positive, negative)}
    )
    plain = envelope_bounds(gait, robot.control.command_rate_hz)
    wider = envelope_bounds(steered, robot.control.command_rate_hz)
    bends = np.array([j.kind == "bend" for j in robot.joints])
    assert np.all(wider.max_abs_velocity >= plain.max_abs_velocity)
    assert np.all(wider.max_abs_position[bends] > plain.max_abs_position[bends])
    assert np.allclose(wider.max_abs_position[~bends], plain.max_abs_position[~bends])


def test_a_steering_block_that_could_flip_a_swing_is_refused() -> None:
    s = np.ones(3)
    with pytest.raises(ValueError, match="below 1"):
        _block(s, s, u_max=1.0)


def test_wrap_angle() -> None:
    assert wrap_angle(3 * np.pi) == pytest.approx(-np.pi)
    assert wrap_angle(0.5) == 0.5
