"""The studio's refusals: one small tree under ``shared.errors.SnakegaitError``.

A refusal is the user's to fix — a setting out of range, a file of the wrong kind, an input the
method cannot use — and ``snakegait-studio`` prints it as one line and exits 2.  Anything else
that escapes a command is a bug and shows its traceback (exit 1): raise a bare ``ValueError``
only for a caller's programming error (an array of the wrong shape from our own code).

Each class is also a ``ValueError``, so ``except ValueError`` around the studio's calls still
catches them.
"""

from __future__ import annotations

from shared.errors import SnakegaitError


class StudioError(SnakegaitError, ValueError):
    """A refusal of the studio: an input it cannot use; the message names it and the limit."""


class ConfigError(StudioError):
    """An experiment's config, an env, PPO, training, search or report setting out of range."""


class FitError(StudioError):
    """A trajectory, rollout or gait the fit, distillation, search or warm start cannot use."""
