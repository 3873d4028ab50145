"""The workstation side: MuJoCo models, the line-following environment, PPO gait search,
rollouts, fitting, certification and signing, and rerun views.

Needs the ``studio`` extra (``pip install 'snakegait[studio]'``): its core (mujoco, gymnasium) is
checked here, once, and the rest is imported through :func:`studio.extras.require` by the code
that needs it; either way a missing package is an error that says how to install it (the rule is
in :mod:`studio.extras`).
"""

from studio.extras import check_core

check_core()
