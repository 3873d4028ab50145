"""Gaits: from a rollout to a certified formula, and gaits found without RL.

Above :mod:`studio.sim` and :mod:`studio.task` (fits read recorded rollouts; certification
replays in the physics), below :mod:`studio.learn` (whose evaluations distil through here):

* :mod:`studio.gaits.fit` (paper eq. 8 and 9 fitted to joint trajectories),
  :mod:`studio.gaits.periodic` (a rollout's periodic part as a fit: exact period, time origin)
  and :mod:`studio.gaits.limits` (coefficients moved into the certified limits; the ramps);
* :mod:`studio.gaits.certify` — bounds and the closed-loop replay; the certificate;
* :mod:`studio.gaits.pipeline` — the one place rollout → fit → gait file → certify is joined;
* :mod:`studio.gaits.search` (CMA-ES in the certified space), :mod:`studio.gaits.serpentoid_tune`
  (the eq. 1 baseline), both on one loop (:mod:`studio.gaits.cmaes`), and :mod:`studio.gaits.acf`
  (annealed chain fitting; the windup and jump detectors are in ``studio.task.metrics``);
* :mod:`studio.gaits.robustness` — a gait replayed on the model variants.
"""
