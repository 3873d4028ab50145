"""Fuzz the robot's gait loader: every input is refused (exit 2, one line) or is valid and signed.

    .venv/bin/python benchmarks/fuzz_gait.py [--inputs 10000] [--seed 0]

The input is a committed, certified gait (``gaits/eels-fourier-k4h.json``) signed here by a key
put in a fresh trusted-key directory.  Four families, in equal shares:

- ``bytes``: byte-level mutations of the signed gait file (bit flips, byte changes, inserts,
  deletions, truncation, duplicated spans), the signature left as it was;
- ``signature``: the same mutations of the ``.minisig`` file, the gait left as it was (an edit
  of the unsigned untrusted-comment line may be accepted: the gait is still what was signed);
- ``json-forged``: structure-aware mutations (hypothesis: a number changed, a key dropped or
  added, a value of another type, a list emptied or grown) re-serialised, the old signature kept;
- ``json-resigned``: the same mutations, re-signed by the trusted key (what a careless but
  trusted studio could produce) or by an untrusted one (alternately).

Each input goes through ``snakegait-onboard verify`` in this process.  Outcomes: *refused* (exit
2, one line on stderr), *accepted* (exit 0), or a *crash* (any other exit or exception) or a
*hang* (over 1 s).  An accepted input must be byte-identical to what the trusted key signed, and
its gait must stay inside the robot's envelope and rate limits when sampled densely (an oracle
apart from the verifier's own analytic bounds).  Prints the counts per family; exit 1 on any
crash, hang or accepted forgery (each is written to ``--found DIR`` for a regression test).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from onboard.cli import main as onboard
from shared.gaiteval import coefficients, positions
from shared.gaitfile import parse_gait
from shared.gaitsig import trusted_comment_for
from shared.minisign import generate_key, sign, write_key_pair
from shared.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "gaits" / "eels-fourier-k4h.json"
HANG_S = 1.0


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """One to four random byte-level edits of ``data``."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        kind = rng.randrange(6)
        at = rng.randrange(max(1, len(out)))
        if kind == 0 and out:
            out[at] ^= 1 << rng.randrange(8)
        elif kind == 1 and out:
            out[at] = rng.randrange(256)
        elif kind == 2:
            out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        elif kind == 3 and out:
            del out[at : at + rng.randint(1, 16)]
        elif kind == 4:
            del out[at:]
        else:
            span = bytes(out[at : at + rng.randint(1, 64)])
            out[at:at] = span
    return bytes(out)


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    found = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            found += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found += _paths(item, (*prefix, index))
    return found


ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


def json_mutations(document: dict[str, Any]) -> st.SearchStrategy[bytes]:
    """Structure-aware mutations of ``document``, serialised (1 to 3 edits each)."""
    paths = [p for p in _paths(document) if p]

    @st.composite
    def mutation(draw: st.DrawFn) -> bytes:
        doc = json.loads(json.dumps(document))
        for _ in range(draw(st.integers(1, 3))):
            _edit(draw, doc, draw(st.sampled_from(paths)))
        indent = draw(st.sampled_from([None, 1, 2]))
        return json.dumps(doc, indent=indent, allow_nan=True).encode()

    return mutation()


ACTIONS = ["number", "drop", "add", "retype", "empty", "grow"]
FACTORS = [-1.0, 0.0, 0.5, 1.0001, 2.0, 10.0, 1e6, -1e-9]


def _edit(draw: st.DrawFn, doc: Any, path: tuple[Any, ...]) -> None:
    try:
        parent = doc
        for step in path[:-1]:
            parent = parent[step]
        current = parent[path[-1]]
    except (KeyError, IndexError, TypeError):
        return  # an earlier edit removed or retyped the way there
    leaf, action = path[-1], draw(st.sampled_from(ACTIONS))
    number = isinstance(current, int | float) and not isinstance(current, bool)
    if action == "number" and number:
        parent[leaf] = current * draw(st.sampled_from(FACTORS)) + draw(st.floats(-1.0, 1.0))
    elif action == "drop" and isinstance(parent, dict):
        del parent[leaf]
    elif action == "add" and isinstance(parent, dict):
        parent[draw(st.text(min_size=1, max_size=8))] = draw(ODD_VALUES)
    elif action == "retype":
        parent[leaf] = draw(ODD_VALUES)
    elif action == "empty" and isinstance(current, list | dict):
        parent[leaf] = type(current)()
    elif action == "grow" and isinstance(current, list) and current:
        current.append(json.loads(json.dumps(current[-1])))


class Harness:
    def __init__(self, work: Path) -> None:
        self.work = work
        self.robot = load_robot("eels")
        self.key = generate_key()
        self.stranger = generate_key()
        self.keys = work / "trusted"
        write_key_pair(self.key, self.keys, "trusted")
        (self.keys / "trusted.key").unlink()
        self.base = BASE.read_bytes()
        self.document = json.loads(self.base)
        self.signature = self.sign_gait_bytes(self.base, self.key)
        self.counts: Counter[tuple[str, str]] = Counter()
        self.found: list[tuple[str, str, bytes, str]] = []
        self.slowest = 0.0

    def sign_gait_bytes(self, data: bytes, key: Any) -> str:
        gait = parse_gait(data)
        return sign(data, key, trusted_comment_for(gait))

    def check(self, family: str, data: bytes, signature: str, trusted_signed: bool) -> None:
        gait_path, sig_path = self.work / "gait.json", self.work / "gait.json.minisig"
        gait_path.write_bytes(data)
        sig_path.write_bytes(signature.encode("utf-8", errors="surrogateescape"))
        out, err = io.StringIO(), io.StringIO()
        start = time.perf_counter()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = onboard(
                    ["verify", str(gait_path), "--keys", str(self.keys), "--robot", "eels"]
                )
        except BaseException as exc:
            self._found(family, "crash", data, f"{type(exc).__name__}: {exc}")
            return
        elapsed = time.perf_counter() - start
        self.slowest = max(self.slowest, elapsed)
        if elapsed > HANG_S:
            self._found(family, "hang", data, f"{elapsed:.2f} s")
        if code == 2 and err.getvalue().count("\n") == 1:
            self.counts[(family, "refused")] += 1
        elif code == 0:
            self._accepted(family, data, trusted_signed)
        else:
            self._found(family, "crash", data, f"exit {code}: {err.getvalue()!r}")

    def _accepted(self, family: str, data: bytes, trusted_signed: bool) -> None:
        if not trusted_signed:
            self._found(family, "forgery", data, "accepted without a trusted signature")
            return
        gait = parse_gait(data)
        c = coefficients(gait)
        t = np.linspace(0.0, 4.0, 4001)
        q = positions(c, t)
        lower, upper = self.robot.safe_position_limits()
        rate = np.abs(np.diff(q, axis=0)) / (t[1] - t[0])
        if (q < lower - 1e-6).any() or (q > upper + 1e-6).any():
            self._found(family, "unsafe", data, "accepted gait leaves the envelope")
        elif (rate > self.robot.velocity_limits() + 1e-3).any():
            self._found(family, "unsafe", data, "accepted gait beats the rate limit")
        else:
            self.counts[(family, "accepted")] += 1

    def _found(self, family: str, kind: str, data: bytes, detail: str) -> None:
        self.counts[(family, kind)] += 1
        self.found.append((family, kind, data, detail))


def fuzz(inputs: int, seed: int, work: Path) -> Harness:
    """Run ``inputs`` inputs (a quarter per family) in the folder ``work``; returns the harness
    with its counts and findings."""
    share = max(1, inputs // 4)
    h = Harness(work)
    rng = random.Random(seed)
    for _ in range(share):
        h.check("bytes", mutate_bytes(h.base, rng), h.signature, trusted_signed=False)
    for _ in range(share):
        text = mutate_bytes(h.signature.encode(), rng).decode("utf-8", errors="surrogateescape")
        # minisign signs neither the untrusted comment (line 1) nor anything after line 4:
        # with lines 2-4 intact the gait *is* what the trusted key signed.
        intact = text.splitlines()[1:4] == h.signature.splitlines()[1:4]
        h.check("signature", h.base, text, trusted_signed=intact)
    fuzz_settings = settings(
        max_examples=share,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )

    @fuzz_settings
    @given(json_mutations(h.document))
    def forged(data: bytes) -> None:
        h.check("json-forged", data, h.signature, trusted_signed=data == h.base)

    turn = [0]

    @fuzz_settings
    @given(json_mutations(h.document))
    def resigned(data: bytes) -> None:
        turn[0] += 1
        trusted = turn[0] % 2 == 0
        key = h.key if trusted else h.stranger
        try:
            signature = h.sign_gait_bytes(data, key)
        except Exception:
            signature = sign(data, key, "snakegait x")
        h.check("json-resigned", data, signature, trusted_signed=trusted)

    forged()
    resigned()
    return h


FAMILIES = ["bytes", "signature", "json-forged", "json-resigned"]
KINDS = ["refused", "accepted", "crash", "hang", "forgery", "unsafe"]


def findings(h: Harness) -> int:
    return sum(n for (_, kind), n in h.counts.items() if kind in KINDS[2:])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=10_000, help="total inputs (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--found", type=Path, help="write every finding here")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="fuzz-gait-"))
    started = time.perf_counter()
    try:
        h = fuzz(args.inputs, args.seed, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    wall = time.perf_counter() - started
    print(f"{'family':<14}" + "".join(f"{k:>10}" for k in KINDS))
    for family in FAMILIES:
        print(f"{family:<14}" + "".join(f"{h.counts[(family, k)]:>10}" for k in KINDS))
    total = sum(h.counts.values())
    bad = findings(h)
    print(f"{total} inputs in {wall:.0f} s; slowest {h.slowest * 1000:.1f} ms; findings: {bad}")
    if args.found and h.found:
        args.found.mkdir(parents=True, exist_ok=True)
        for number, (family, kind, data, detail) in enumerate(h.found):
            (args.found / f"{number:03d}-{family}-{kind}.json").write_bytes(data)
            print(f"  {number:03d} {family} {kind}: {detail[:160]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
