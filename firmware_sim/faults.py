"""Fault injection for the simulated actuators, from a TOML file; seeded and reproducible.

```toml
seed = 7                       # one RNG for the whole file: same seed, same faults

[[fault]]
kind = "drop_replies"          # drop this fraction of a node's replies
nodes = [3, 4]                 # CAN IDs, or "all" (the default)
fraction = 0.25

[[fault]]
kind = "delay_replies"         # hold each reply back by a random delay, seconds
distribution = "uniform"       # "fixed" (value), "uniform" (low, high), "normal" (mean, std)
low = 0.001
high = 0.004

[[fault]]
kind = "dead"                  # stop replying (and commanding torque) after `after` seconds
after = 2.0

[[fault]]
kind = "stuck"                 # "encoder": reports a frozen position; "locked": joint held
mode = "encoder"
after = 1.0

[[fault]]
kind = "wrong_id"              # replies carry another actuator ID in byte 0
fraction = 0.1
reply_id = 99

[[fault]]
kind = "corrupt"               # flip every bit of one payload byte of a reply
fraction = 0.1
byte = 3

[[fault]]
kind = "bus_off"               # the whole simulated bus side neither receives nor sends
start = 1.0
duration = 0.5

[[fault]]
kind = "imu"                   # the IMU (firmware_sim/imu.py) misbehaves from `start` s on
mode = "silent"                # silent | stuck (repeats its last frames) | nan | non_unit |
start = 8.0                    #   spin (an impossible rate) | wrong_id (sends on `wrong_id`)
duration = 2.0                 # s (default: until the end)

[[fault]]
kind = "pose"                  # the position source (firmware_sim/pose.py) misbehaves
mode = "jump"                  # silent | stuck (repeats its last frame) | jump (5 m off) | nan
start = 8.0
duration = 0.5
```
"""

from __future__ import annotations

import json
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shared.errors import SnakegaitError, one_line

_CONFIG = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)
Nodes = Literal["all"] | tuple[Annotated[int, Field(ge=1, le=0x7FF)], ...]
Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Seconds = Annotated[float, Field(ge=0.0)]


class FaultsFileError(SnakegaitError, ValueError):
    """A faults file is unreadable or invalid."""


class DropReplies(BaseModel):
    model_config = _CONFIG
    kind: Literal["drop_replies"]
    nodes: Nodes = "all"
    fraction: Fraction


class DelayReplies(BaseModel):
    model_config = _CONFIG
    kind: Literal["delay_replies"]
    nodes: Nodes = "all"
    distribution: Literal["fixed", "uniform", "normal"]
    value: Seconds = 0.0
    low: Seconds = 0.0
    high: Seconds = 0.0
    mean: Seconds = 0.0
    std: Seconds = 0.0


class Dead(BaseModel):
    model_config = _CONFIG
    kind: Literal["dead"]
    nodes: Nodes = "all"
    after: Seconds


class Stuck(BaseModel):
    model_config = _CONFIG
    kind: Literal["stuck"]
    nodes: Nodes = "all"
    mode: Literal["encoder", "locked"]
    after: Seconds = 0.0


class WrongId(BaseModel):
    model_config = _CONFIG
    kind: Literal["wrong_id"]
    nodes: Nodes = "all"
    fraction: Fraction
    reply_id: Annotated[int, Field(ge=0, le=255)]


class Corrupt(BaseModel):
    model_config = _CONFIG
    kind: Literal["corrupt"]
    nodes: Nodes = "all"
    fraction: Fraction
    byte: Annotated[int, Field(ge=0, le=5)]


class BusOff(BaseModel):
    model_config = _CONFIG
    kind: Literal["bus_off"]
    start: Seconds
    duration: Seconds


class ImuFault(BaseModel):
    model_config = _CONFIG
    kind: Literal["imu"]
    mode: Literal["silent", "stuck", "nan", "non_unit", "spin", "wrong_id"]
    start: Seconds = 0.0
    duration: Seconds | None = None  # None: until the end
    wrong_id: Annotated[int, Field(ge=1, le=0x7FE)] = 0x300  # its frames' ID (mode wrong_id)


ImuMode = Literal["silent", "stuck", "nan", "non_unit", "spin", "wrong_id"]
PoseMode = Literal["silent", "stuck", "jump", "nan"]


class PoseFault(BaseModel):
    model_config = _CONFIG
    kind: Literal["pose"]
    mode: PoseMode
    start: Seconds = 0.0
    duration: Seconds | None = None  # None: until the end


Fault = Annotated[
    DropReplies | DelayReplies | Dead | Stuck | WrongId | Corrupt | BusOff | ImuFault | PoseFault,
    Field(discriminator="kind"),
]


class FaultsFile(BaseModel):
    model_config = _CONFIG
    seed: int = 0
    fault: tuple[Fault, ...] = ()


def parse_faults(text: str, source: str = "<faults>") -> FaultsFile:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FaultsFileError(f"{source}: not valid TOML: {exc}") from exc
    try:
        return FaultsFile.model_validate_json(json.dumps(data))
    except ValidationError as exc:
        raise FaultsFileError(one_line(source, exc)) from exc


def load_faults(path: str | Path) -> FaultsFile:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FaultsFileError(f"{path}: cannot read faults file: {exc}") from exc
    return parse_faults(text, str(path))


def _applies(nodes: Nodes, can_id: int) -> bool:
    return nodes == "all" or can_id in nodes


@dataclass
class FaultInjector:
    """Applies a faults file; ``counts`` says how often each fault acted (for tests)."""

    faults: FaultsFile
    counts: Counter[str] = field(default_factory=Counter)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.faults.seed)

    def bus_off(self, now: float) -> bool:
        return any(
            isinstance(f, BusOff) and f.start <= now < f.start + f.duration
            for f in self.faults.fault
        )

    def dead(self, can_id: int, now: float) -> bool:
        return any(
            isinstance(f, Dead) and _applies(f.nodes, can_id) and now >= f.after
            for f in self.faults.fault
        )

    def stuck(self, can_id: int, now: float) -> Literal["encoder", "locked"] | None:
        for f in self.faults.fault:
            if isinstance(f, Stuck) and _applies(f.nodes, can_id) and now >= f.after:
                return f.mode
        return None

    def imu(self, now: float) -> tuple[ImuMode | None, int]:
        """The IMU's fault mode at ``now`` (None: healthy) and the ID a wrong-ID fault uses."""
        for f in self.faults.fault:
            if (
                isinstance(f, ImuFault)
                and f.start <= now
                and (f.duration is None or now < f.start + f.duration)
            ):
                return f.mode, f.wrong_id
        return None, 0

    def pose(self, now: float) -> PoseMode | None:
        """The position source's fault mode at ``now`` (None: healthy)."""
        for f in self.faults.fault:
            if (
                isinstance(f, PoseFault)
                and f.start <= now
                and (f.duration is None or now < f.start + f.duration)
            ):
                return f.mode
        return None

    def reply(self, can_id: int, data: bytes, now: float) -> tuple[bytes, float] | None:
        """The reply as it leaves the node (possibly altered) and its delay, or None if dropped."""
        delay = 0.0
        out = bytearray(data)
        for f in self.faults.fault:
            if not hasattr(f, "nodes") or not _applies(f.nodes, can_id):
                continue
            if isinstance(f, Dead) and now >= f.after:
                self.counts["dead"] += 1
                return None
            if isinstance(f, DropReplies) and self.rng.random() < f.fraction:
                self.counts["drop_replies"] += 1
                return None
            if isinstance(f, WrongId) and self.rng.random() < f.fraction:
                out[0] = f.reply_id
                self.counts["wrong_id"] += 1
            if isinstance(f, Corrupt) and self.rng.random() < f.fraction:
                out[f.byte] ^= 0xFF
                self.counts["corrupt"] += 1
            if isinstance(f, DelayReplies):
                delay += self._delay(f)
                self.counts["delay_replies"] += 1
        return bytes(out), delay

    def _delay(self, f: DelayReplies) -> float:
        if f.distribution == "fixed":
            return f.value
        if f.distribution == "uniform":
            return float(self.rng.uniform(f.low, f.high))
        return max(0.0, float(self.rng.normal(f.mean, f.std)))
