"""Gaits: from a rollout to a certified formula, and gaits found without RL.

Above :mod:`studio.sim` and :mod:`studio.task` (fits read recorded rollouts; certification
replays in the physics), below :mod:`studio.learn` (whose evaluations distil through here):

* :mod:`studio.gaits.fit` (paper eq. 8 and 9 fitted to joint trajectories) and
  :mod:`studio.gaits.distill` (a fit made certifiable: exact period, projection into the
  limits, the gait file);
* :mod:`studio.gaits.certify` — bounds and the closed-loop replay; the certificate;
* :mod:`studio.gaits.pipeline` — the one place rollout → fit → certify is joined;
* :mod:`studio.gaits.search` (CMA-ES in the certified space), :mod:`studio.gaits.serpentoid_tune`
  (the eq. 1 baseline) and :mod:`studio.gaits.acf` (annealed chain fitting, with windup and jump
  detectors);
* :mod:`studio.gaits.robustness` — a gait replayed on the model variants.
"""
