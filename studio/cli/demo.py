"""``snakegait-studio demo``: the demo run (``studio.demo``) and its summary table."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from studio.demo import DemoSettings, run_demo


def main_demo(args: argparse.Namespace) -> int:
    outcome = run_demo(
        DemoSettings(
            robot=args.robot,
            policy=args.policy,
            gait=args.gait,
            form=args.form,
            k=args.k,
            harmonic=args.harmonic,
            duration=args.duration,
            out=args.out,
            steer=args.steer,
        )
    )
    if outcome.summary is not None:
        print_summary(outcome.summary, outcome.out)
    return outcome.exit_code


def print_summary(s: dict[str, Any], out: Path) -> None:
    """The demo's summary (``studio.demo.DemoOutcome.summary``) as the table it prints last."""
    bus, replay = s["bus_run"], s["replay"] or {}
    free = s.get("open_loop_replay") or {}
    steered = s.get("steered", False)
    nan = float("nan")

    def row(name: str, key: str, digits: int) -> tuple[str, str, str, str]:
        return (
            name,
            f"{bus[key]:.{digits}f}",
            f"{replay.get(key, nan):.{digits}f}",
            f"{free.get(key, nan):.{digits}f}" if steered else "",
        )

    rows = [
        (
            "",
            "bus (firmware_sim)",
            "steered replay" if steered else "studio replay",
            "open-loop replay" if steered else "",
        ),
        row("distance along the line, m", "distance", 2),
        row("speed, m/s", "speed", 3),
        row("lateral divergence, m", "lateral_divergence", 2),
        row("simulated time, s", "duration", 1),
    ]
    width = max(len(r[0]) for r in rows)
    print()
    print(f"snakegait demo: {s['robot']}, gait {s['gait']} from {s['source']}")
    print(f"  bus: {s['bus']}; firmware_sim in its {s['firmware_sim']}")
    print(
        "  steering on heading (firmware_sim's IMU), holding the gait's line"
        if steered
        else "  open-loop (no steering block)"
    )
    for name, a, b, c in rows:
        print(f"  {name:<{width}}  {a:>18}  {b:>14}  {c:>16}")
    print(f"  bus / replay distance: {s['distance_ratio']:.3f} (goal ≥ 0.95)")
    print(
        f"  onboard: {s['frames_sent']} frames sent, {s['cycles']} cycles, {s['overruns']} "
        f"overruns, {s['clamps']} clamps, faults: {', '.join(s['faults']) or 'none'}, final "
        f"state {s['final_state']}"
    )
    print(f"  logs: {out / 'onboard' / 'can.log'}, {out / 'onboard' / 'events.jsonl'}")
    print(f"  ground truth: {out / 'telemetry.jsonl'}; summary: {out / 'summary.json'}")
    print(f"  wall time {s['wall_s']:.0f} s")
