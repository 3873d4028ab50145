"""Learning: PPO on the task, and the policies it writes.

* :mod:`studio.learn.train` — the typed run config, training, evaluation callbacks, the zoo
  entry files; :mod:`studio.learn.evaluation` — evaluations that distil their rollout and
  select on the certified gait;
* :mod:`studio.learn.warmstart` — behaviour cloning of an open-loop gait before PPO;
* :mod:`studio.learn.vecenv` — the vectorised env over the cores;
* :mod:`studio.learn.policy` — a saved policy (or the hand-made gait) as a function of its env.
"""
