"""Views of runs and results.

* :mod:`studio.view.recording` — a rollout, an onboard log or a demo folder as a rerun
  recording (``snakegait-studio view``);
* :mod:`studio.view.report` — the paper's comparison regenerated as a Markdown report with
  figures (``snakegait-studio report``).
"""
