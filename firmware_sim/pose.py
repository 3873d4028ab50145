"""The simulated position source: firmware_sim's plant truth as a localization system's fixes.

On whenever the description names a pose source and the plant has bodies (the MuJoCo plant): at
``pose.rate_hz`` it sends the virtual chassis origin (the links' mean centre) in the ground plane
through ``shared.pose``'s codec, with Gaussian noise of ``noise`` m per axis and ``latency`` s
of delay (:class:`PoseErrors`).  Faults (``firmware_sim.faults``, kind ``pose``) make it silent,
stuck (repeating its last frame, counter and all), jump (``jump`` m off, then back), or send NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from firmware_sim.faults import FaultInjector
from shared.pose import encode_position
from shared.robot import Pose

FloatArray = npt.NDArray[np.float64]
JUMP = 5.0  # m a jump fault moves the fix by


@dataclass(frozen=True)
class PoseErrors:
    noise: float = 0.02  # m, 1σ per axis
    latency: float = 0.05  # s
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("noise", "latency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"pose {name} must be ≥ 0, got {value}")


@dataclass
class PoseSim:
    """Truth in (:meth:`sample`), frames out with the instant they are due on the bus."""

    pose: Pose
    errors: PoseErrors = field(default_factory=PoseErrors)
    faults: FaultInjector | None = None
    seq: int = 0
    next_due: float = 0.0
    _last: bytes | None = None

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.errors.seed + 7919)
        self.period = 1.0 / self.pose.rate_hz

    def sample(self, now: float, origin: FloatArray) -> list[tuple[float, int, bytes]]:
        """At simulated time ``now`` with the true chassis origin (3,) m: the frames due."""
        frames: list[tuple[float, int, bytes]] = []
        while now + 1e-12 >= self.next_due:
            frame = self._frame(self.next_due, origin)
            if frame is not None:
                frames.append((self.next_due + self.errors.latency, self.pose.can_id, frame))
            self.next_due += self.period
        return frames

    def _frame(self, instant: float, origin: FloatArray) -> bytes | None:
        mode = None if self.faults is None else self.faults.pose(instant)
        if mode is not None and self.faults is not None:
            self.faults.counts[f"pose_{mode}"] += 1
        if mode == "silent":
            return None
        if mode == "stuck" and self._last is not None:
            return self._last
        x, y = origin[:2] + self.errors.noise * self.rng.normal(size=2)
        if mode == "jump":
            x += JUMP
        if mode == "nan":
            x = math.nan
        self.seq += 1
        self._last = encode_position(float(x), float(y), self.seq)
        return self._last
