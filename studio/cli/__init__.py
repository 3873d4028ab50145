"""``snakegait-studio``: the command line, thin over the library.

:mod:`studio.cli.app` builds the parser and dispatches each command to one handler;
:mod:`studio.cli.gait` holds the gait commands (fit, certify, keygen, sign, distill, search,
tune) and :mod:`studio.cli.rollout` the rollout command.  The studio's optional packages
(torch, rerun, matplotlib...: :mod:`studio.extras`) are imported by the handler that needs them,
so ``--help`` and the light commands start without them.
"""

from studio.cli.app import main

__all__ = ["main"]
