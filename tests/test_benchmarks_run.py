"""Every script in benchmarks/ runs, on a tiny budget, and prints its table: a figure in the
docs is only as good as the script that reproduces it.

Before, ``benchmarks/onboard_speed.py`` crashed (``Executor`` had no ``_ramp_start`` outside
``run``), so the README's executor figure could not be reproduced and nothing noticed.  A new
script must get a row here (the first test fails until it does)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"
ROLLOUT = "{tmp}/rollout.npz"  # made by the fixture below, for the scripts that fit one

# script → (arguments for a tiny budget, a line its output must hold)
TINY: dict[str, tuple[list[str], str]] = {
    "bus_fidelity.py": (["gaits/seels-serpentoid.json:seels:2"], "seels-serpentoid"),
    "can_transports.py": (["--cycles", "20", "--rounds", "1"], "virtual"),
    "cycle_basins.py": (
        [
            *("studio/zoo/gaits/eels-smooth-k2h-ff.json", "--factor", "1.3", "--shift", "0.4"),
            *("--starts", "1", "--duration", "3"),
        ],
        "| 1.3 | 0.4 (0.340) |",
    ),
    "demo_reliability.py": (["--runs", "1", "--robot", "seels", "--duration", "2"], " of 1"),
    "env_speed.py": (["--steps", "40", "--repeats", "1"], "steps/s"),
    "fault_properties.py": (["--scenarios", "4"], "violations"),
    "fit_distance.py": (
        [ROLLOUT, "--k", "1", "--modes", "harmonic", "--no-serpentoid", "--signal", "position"],
        "fitting its position signal",
    ),
    "fuzz_gait.py": (["--inputs", "40"], "findings: 0"),
    "fwsim_speed.py": ([], "commands handled/s"),
    "gait_sensitivity.py": (
        [
            "gaits/seels-serpentoid.json",
            "--robot",
            "seels",
            "--draws",
            "1",
            "--frictions",
            "0.9",
            "--ramps",
            "0.5",
            "--duration",
            "3",
        ],
        "heading",
    ),
    "mutation.py": (["--mutants", "onboard.guards.x_envelope_guard__mutmut_1"], "score:"),
    "onboard_rt_options.py": (["--rate", "100", "--seconds", "0.5"], "Hz"),
    "onboard_speed.py": (["--hold-seconds", "0.5", "--rates", "100"], "K = 75"),
    "physics_limit.py": (
        [
            *("--robot", "seels", "--physics-dt", "0.005", "--config", "default"),
            *("--steps", "256", "--n-envs", "2", "--seconds", "0.3"),
        ],
        "| seels | 5 ms | batch | 2 |",
    ),
    "physics_step.py": (["--steps", "20"], "steps/s"),
    "process_faults.py": (["--trials", "2"], " of 2 in "),
    "stop_anywhere.py": (
        [
            *("studio/zoo/gaits/seels-straight-k2h-cma.json", "--stops", "1"),
            *("--ramp-out", "1.3", "--drawn"),
        ],
        "| seels-straight-k2h-cma.json | 1.3 |",
    ),
    "steering_hold.py": (
        [
            "studio/zoo/gaits/eels-smooth-k4h-cma-steer2.json",
            *("--start", "studio/zoo/gaits/eels-smooth-k4h-cma-mirror-steer.json"),
            *("--draws", "1", "--duration", "3", "--lookahead", "5.5"),
            *("--pose", "--fix-time-constant", "2"),
        ],
        # draw 0's line is 13.8° to the right: the mirror start, named in the last column, runs
        "| eels-smooth-k4h-cma-mirror-steer.json |",
    ),
    "steering_cost.py": (
        ["--cycles", "200", "--paced-cycles", "20", "--repeats", "1"],
        "with / without",
    ),
    "steering_turn.py": (["--duration", "8", "--at", "1"], "turns settled"),
    "steering_square.py": (["--duration", "3"], "waypoints within"),
    "recipe_time.py": (
        [
            *("--out", "{tmp}/recipe", "--budgets", "64", "64", "64"),
            *("--n-envs", "2", "--n-steps", "16", "--batch-size", "32"),
        ],
        "| all |",
    ),
    "search_speed.py": (
        [
            *("--gait", "gaits/seels-serpentoid.json", "--robot", "seels"),
            *("--budget", "3", "--duration", "1", "--workers", "2", "--repeats", "1"),
        ],
        "Ceiling on 2 processes",  # exit 0 only with the same best candidate both ways
    ),
    "soak.py": (["--minutes", "0.05"], "onboard exit"),
    "train_speed.py": (
        ["--config", "studio/configs/default.toml", "--robot", "seels", "--steps", "256"],
        "steps/s",
    ),
    "view_speed.py": (["--minutes", "0.02", "--robot", "seels"], ".rrd"),
    "zoo_robustness.py": (["--entries", "seels-robust", "--seeds", "1"], "seels-robust"),
}


# Scripts whose exit status is a verdict (exit 1), not a crash: on a goal a tiny budget cannot
# reach (the mutation score of one mutant, the RSS growth of a soak shorter than its two
# samples), or on real-time runs that a loaded 2-core machine may lose (the demo, the kill
# trials, the soak's loop).  This test asks that they run and report; their figures are theirs.
VERDICT_EXIT = {
    name: {0, 1} for name in ("mutation.py", "soak.py", "demo_reliability.py", "process_faults.py")
}


def test_every_benchmark_has_a_tiny_run() -> None:
    scripts = sorted(p.name for p in BENCHMARKS.glob("*.py"))
    assert scripts == sorted(TINY), "add the new script's tiny budget to TINY"


@pytest.fixture(scope="module")
def rollout(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bench")
    subprocess.run(
        [
            *(sys.executable, "-m", "studio", "rollout", "handmade", "--robot", "seels"),
            *("--steps", "120", "--out", str(folder / "rollout.npz")),
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(TINY))
def test_the_benchmark_runs_on_a_tiny_budget(script: str, rollout: Path) -> None:
    arguments, expected = TINY[script]
    arguments = [a.replace("{tmp}", str(rollout)) for a in arguments]
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *arguments],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode in VERDICT_EXIT.get(script, {0}), (
        done.stdout[-2000:] + done.stderr[-3000:]
    )
    assert expected in done.stdout, done.stdout[-3000:]
