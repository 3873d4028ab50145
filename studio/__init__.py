"""The workstation side: MuJoCo models, the line-following environment, PPO gait search,
rollouts, fitting, certification and signing, and rerun views.

Needs the ``studio`` extra (``pip install 'snakegait[studio]'``); :func:`studio.extras.require`
turns a missing dependency into an error that says so.
"""
