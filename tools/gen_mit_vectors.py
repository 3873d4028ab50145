#!/usr/bin/env python3
"""Write shared/vectors/mit.json: golden MIT command and reply frames.

The bytes are computed here by an independent reference (exact rational arithmetic and plain
integer bit packing, as the mini-cheetah firmware lays the fields out, but rounding to nearest),
not by ``shared.mit``; the tests then hold the codec, and the DBC file read by cantools, to them.
Run from the repository root: ``python3 tools/gen_mit_vectors.py``.  Standard library only.
"""

from __future__ import annotations

import json
import math
import random
from fractions import Fraction
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "shared" / "vectors" / "mit.json"

RANGES = {
    # The joint actuators of shared/robots/eels.toml and seels.toml (actuator "qdd200").
    "qdd200": {
        "p": [-12.5, 12.5],
        "v": [-65.0, 65.0],
        "kp": [0.0, 2000.0],
        "kd": [0.0, 100.0],
        "t": [-200.0, 200.0],
        "i": [-40.0, 40.0],
    },
    # The protocol's usual defaults (mini-cheetah / DESIGN.md), for a second range set.
    "mit_default": {
        "p": [-12.5, 12.5],
        "v": [-65.0, 65.0],
        "kp": [0.0, 500.0],
        "kd": [0.0, 5.0],
        "t": [-18.0, 18.0],
        "i": [-40.0, 40.0],
    },
}
CMD_BITS = {"p": 16, "v": 12, "kp": 12, "kd": 12, "t": 12}
REPLY_BITS = {"p": 16, "v": 12, "i": 12}


def code(x: float, low: float, high: float, bits: int) -> int:
    x = min(max(Fraction(x), Fraction(low)), Fraction(high))
    scaled = (x - Fraction(low)) * (2**bits - 1) / (Fraction(high) - Fraction(low))
    return min(math.floor(scaled + Fraction(1, 2)), 2**bits - 1)


def value(c: int, low: float, high: float, bits: int) -> float:
    return low + c * (high - low) / (2**bits - 1)


def pack_command(codes: dict[str, int]) -> bytes:
    word = 0
    for name, bits in CMD_BITS.items():
        word = (word << bits) | codes[name]
    data = word.to_bytes(8, "big")
    if data[:7] == b"\xff" * 7 and data[7] in (0xFC, 0xFD, 0xFE):
        # Would be read as a mode change: the codec lowers t_ff to code 0xFFB.
        codes = dict(codes, t=0xFFB)
        return pack_command(codes)
    return data


def pack_reply(actuator_id: int, codes: dict[str, int]) -> bytes:
    word = actuator_id
    for name, bits in REPLY_BITS.items():
        word = (word << bits) | codes[name]
    return word.to_bytes(6, "big")


def command_case(name: str, ranges: str, **fields: float) -> dict[str, object]:
    r = RANGES[ranges]
    codes = {f: code(fields[f], *r[f], CMD_BITS[f]) for f in CMD_BITS}
    data = pack_command(codes)
    return {"name": name, "ranges": ranges, "fields": fields, "hex": data.hex()}


def reply_case(name: str, ranges: str, actuator_id: int, **fields: float) -> dict[str, object]:
    r = RANGES[ranges]
    codes = {f: code(fields[f], *r[f], REPLY_BITS[f]) for f in REPLY_BITS}
    return {
        "name": name,
        "ranges": ranges,
        "actuator_id": actuator_id,
        "fields": fields,
        "hex": pack_reply(actuator_id, codes).hex(),
    }


def main() -> None:
    commands = []
    for ranges, r in RANGES.items():
        zero = {"p": 0.0, "v": 0.0, "kp": 0.0, "kd": 0.0, "t": 0.0}
        lows = {f: r[f][0] for f in CMD_BITS}
        highs = {f: r[f][1] for f in CMD_BITS}
        commands.append(command_case("zero", ranges, **zero))
        commands.append(command_case("all minimum", ranges, **lows))
        commands.append(command_case("all maximum", ranges, **highs))
        for f, bits in CMD_BITS.items():
            lsb = value(1, *r[f], bits) - r[f][0]
            commands.append(
                command_case(
                    f"{f} one LSB above minimum", ranges, **dict(lows, **{f: r[f][0] + lsb})
                )
            )
            commands.append(
                command_case(
                    f"{f} one LSB below maximum", ranges, **dict(lows, **{f: r[f][1] - lsb})
                )
            )
            commands.append(
                command_case(f"{f} saturates high", ranges, **dict(zero, **{f: r[f][1] * 10 + 1}))
            )
            commands.append(
                command_case(f"{f} saturates low", ranges, **dict(zero, **{f: r[f][0] * 10 - 1}))
            )
    r = RANGES["qdd200"]
    t_lsb = (r["t"][1] - r["t"][0]) / 4095
    commands.append(
        command_case(
            "would collide with exit frame: t_ff lowered to 0xFFB",
            "qdd200",
            p=12.5,
            v=65.0,
            kp=2000.0,
            kd=100.0,
            t=200.0 - 2 * t_lsb,
        )
    )
    commands.append(
        command_case("typical set-point", "qdd200", p=1.0, v=-2.5, kp=1000.0, kd=50.0, t=0.0)
    )
    commands.append(
        command_case(
            "twist at its hard stop", "qdd200", p=-2 * math.pi, v=0.0, kp=1000.0, kd=50.0, t=0.0
        )
    )
    commands.append(command_case("damping only", "qdd200", p=0.0, v=0.0, kp=0.0, kd=50.0, t=0.0))
    rng = random.Random(20261213)
    for n in range(12):
        fields = {f: round(rng.uniform(*r[f]), 6) for f in CMD_BITS}
        commands.append(command_case(f"random in range {n}", "qdd200", **fields))

    replies = []
    for ranges, r in RANGES.items():
        replies.append(reply_case("zero from actuator 1", ranges, 1, p=0.0, v=0.0, i=0.0))
        replies.append(reply_case("all minimum", ranges, 2, **{f: r[f][0] for f in REPLY_BITS}))
        replies.append(reply_case("all maximum", ranges, 20, **{f: r[f][1] for f in REPLY_BITS}))
        for f, bits in REPLY_BITS.items():
            lsb = value(1, *r[f], bits) - r[f][0]
            others = dict.fromkeys(REPLY_BITS, 0.0)
            replies.append(
                reply_case(
                    f"{f} one LSB above minimum", ranges, 3, **dict(others, **{f: r[f][0] + lsb})
                )
            )
            replies.append(
                reply_case(f"{f} saturates high", ranges, 4, **dict(others, **{f: r[f][1] * 3}))
            )
            replies.append(
                reply_case(f"{f} saturates low", ranges, 5, **dict(others, **{f: r[f][0] * 3}))
            )
    r = RANGES["qdd200"]
    for n in range(8):
        fields = {f: round(rng.uniform(*r[f]), 6) for f in REPLY_BITS}
        replies.append(reply_case(f"random in range {n}", "qdd200", rng.randint(1, 20), **fields))

    document = {
        "about": "Golden MIT mini-cheetah CAN frames; see tools/gen_mit_vectors.py. "
        "Codes: u = floor((clip(x) - min) * (2^bits - 1) / (max - min) + 1/2).",
        "ranges": RANGES,
        "special": {
            "enter": "fffffffffffffffc",
            "exit": "fffffffffffffffd",
            "zero": "fffffffffffffffe",
        },
        "commands": commands,
        "replies": replies,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(document, indent=1) + "\n")
    print(f"wrote {len(commands)} commands and {len(replies)} replies to {OUT}")


if __name__ == "__main__":
    main()
