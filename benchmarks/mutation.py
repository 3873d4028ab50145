"""Mutation testing of the robot side's checks (mutmut): the score, each survivor accounted for.

    .venv/bin/python benchmarks/mutation.py [--max-children N] [--no-run]

What is mutated (``[tool.mutmut]`` in ``pyproject.toml``): ``onboard/guards.py`` (every set-point
and feedback guard), ``shared/mit.py`` (the MIT actuator CAN codec), ``shared/minisign.py`` (the
signature format and its verification) and the gait bounds (``shared/gaiteval.py`` and the
certificate / envelope checks of ``onboard/verify.py``), each mutant against the tests that cover
it (mutmut 3 finds them).  Each mutant is **killed** (a test failed), **survived**, has **no
tests**, or timed out / was suspicious (counted with the survivors).

The script runs ``mutmut run`` (resumable: an interrupted run goes on where it stopped; ``--no-run``
only reads the last results), then prints per function and per file: mutants, killed, and the
survivors that are argued equivalent in ``benchmarks/mutation_equivalent_*.toml`` (one file per
module, each entry with its reason, reviewed like code).  The score is killed / (mutants −
equivalent).  Exit 1 when a survivor is neither killed nor argued, an argued entry names no
mutant or a killed one (mutmut numbers mutants within a function: an edit moves the names), or
the score is under 95 % (the project's mutation-score goal).

A mutant's name is ``module.function__mutmut_N``; ``mutmut show NAME`` prints its diff.
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENT = ROOT / "benchmarks"  # mutation_equivalent_*.toml: one file per mutated module
GOAL = 0.95
_LINE = re.compile(r"^\s*(\S+__mutmut_\d+): (.+)$")


def mutmut(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(Path(sys.executable).parent / "mutmut"), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def results() -> dict[str, str]:
    """Mutant name → status (killed, survived, no tests, timeout, suspicious, ...)."""
    done = mutmut("results", "--all", "true")
    if done.returncode != 0:
        sys.exit(f"mutmut results failed: {done.stderr.strip()[-500:]}")
    found = {}
    for line in done.stdout.splitlines():
        match = _LINE.match(line)
        if match:
            found[match.group(1)] = match.group(2).strip()
    return found


def load_equivalent() -> dict[str, str]:
    """Mutant name → why it is equivalent, from every ``mutation_equivalent_*.toml``."""
    found = {}
    for path in sorted(EQUIVALENT.glob("mutation_equivalent_*.toml")):
        for entry in tomllib.loads(path.read_text()).get("equivalent", []):
            if not str(entry.get("why", "")).strip():
                sys.exit(f"{path.name}: {entry.get('mutant')} has no reason")
            found[entry["mutant"]] = entry["why"]
    return found


def function_of(name: str) -> str:
    return name.rsplit("__mutmut_", 1)[0].replace("xǁ", "").replace("ǁ", ".").replace(".x_", ".")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-children", type=int, default=2, help="parallel mutants (default 2)")
    parser.add_argument("--no-run", action="store_true", help="only report the last results")
    parser.add_argument(
        "--mutants",
        nargs="+",
        metavar="NAME",
        default=[],
        help="run only these mutants (e.g. onboard.guards.x_envelope_guard__mutmut_1), as a "
        "quick check that the run works; the report then covers what mutmut has results for",
    )
    args = parser.parse_args()
    if not args.no_run:
        print("mutmut run ... (minutes; resumable)", flush=True)
        done = mutmut("run", "--max-children", str(args.max_children), *args.mutants)
        if done.returncode != 0:
            print(done.stdout[-2000:], done.stderr[-2000:], sep="\n")
            return 1
    status = results()
    if not status:
        sys.exit("no mutmut results: run without --no-run first")
    equivalent = load_equivalent()
    stale = sorted(set(equivalent) - set(status))
    # An argued mutant that a test kills is a stale argument (mutmut numbers mutants within a
    # function, so an edit can move a name onto another mutant): the entry must go.
    disproved = sorted(name for name in equivalent if status.get(name) == "killed")
    by_function: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    unexplained = []
    for name, state in sorted(status.items()):
        counter = by_function[function_of(name)]
        counter["mutants"] += 1
        if state == "killed":
            counter["killed"] += 1
        elif name in equivalent:
            counter["equivalent"] += 1
        else:
            counter["open"] += 1
            unexplained.append(f"{name}: {state}")
    print(f"{'function':<52} {'mutants':>7} {'killed':>6} {'equiv':>5} {'open':>4}")
    totals: collections.Counter[str] = collections.Counter()
    for function, counter in sorted(by_function.items()):
        totals.update(counter)
        print(
            f"{function:<52} {counter['mutants']:>7} {counter['killed']:>6} "
            f"{counter['equivalent']:>5} {counter['open']:>4}"
        )
    mutants, killed, argued = totals["mutants"], totals["killed"], totals["equivalent"]
    score = killed / max(1, mutants - argued)
    print(
        f"{'total':<52} {mutants:>7} {killed:>6} {argued:>5} {totals['open']:>4}\n"
        f"score: {killed} killed / ({mutants} mutants - {argued} equivalent) = {score:.1%} "
        f"(goal {GOAL:.0%}); killed / all mutants {killed / max(1, mutants):.1%}"
    )
    if stale:
        print(f"{len(stale)} equivalence entries name no current mutant:", *stale[:20])
    if disproved:
        print(f"{len(disproved)} equivalence entries name a killed mutant:", *disproved[:20])
    if unexplained:
        print(f"{len(unexplained)} survivors neither killed nor argued equivalent:")
        print("\n".join(f"  {line}" for line in unexplained))
    return 0 if not (unexplained or stale or disproved) and score >= GOAL else 1


if __name__ == "__main__":
    sys.exit(main())
