"""A certificate written by hand, for the tests of every package that must run a certified gait
without the studio (onboard's verify and executor, the integration runs): the one copy, which
``test_verify`` and its mutation twin ``test_verify_mutants`` share with the rest."""

from __future__ import annotations

import json
from typing import Any

from shared.gaiteval import analytic_bounds, coefficients
from shared.gaitfile import parse_gait


def certify_by_hand(data: dict[str, Any]) -> dict[str, Any]:
    """A certificate from the analytic bounds (what the studio's `certify` will write)."""
    gait = parse_gait(json.dumps(data))
    bounds = analytic_bounds(coefficients(gait))
    data = dict(data)
    data["certificate"] = {
        "certified_at": "2026-12-13T00:00:00Z",
        "code_version": "test",
        "bounds": [
            {
                "joint": name,
                "max_abs_position": float(p),
                "max_abs_velocity": float(v),
                "max_abs_acceleration": float(a),
            }
            for name, p, v, a in zip(
                gait.joint_names,
                bounds.max_abs_position,
                bounds.max_abs_velocity,
                bounds.max_abs_acceleration,
                strict=True,
            )
        ],
        "checks": [
            {
                "name": "position",
                "passed": True,
                "value": 0.5,
                "limit": 1.4,
                "margin": 0.1,
                "unit": "rad",
            }
        ],
        "replay": {
            "duration": 30.0,
            "distance": 10.0,
            "speed": 0.33,
            "lateral_divergence": 0.4,
            "peak_torque": 100.0,
            "max_tracking_error": 0.05,
            "guard_clamps": 0,
        },
    }
    return data
