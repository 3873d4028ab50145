"""The learning curve is drawn from a run's CSV as ``studio.learn.train`` wrote it (a committed
zoo run's), and a CSV with no evaluation yet draws nothing."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image

from studio.artefacts import ZOO
from studio.view.curves import plot_learning_curve


def test_a_run_csv_draws_and_an_empty_one_draws_nothing(tmp_path: Path) -> None:
    csv = ZOO / "seels" / "learning_curve.csv"
    plot_learning_curve(csv, tmp_path / "curve.png")
    height, width, _ = matplotlib.image.imread(tmp_path / "curve.png").shape
    assert (height, width) == (600, 700)  # 7 × 6 in at 100 dpi
    empty = tmp_path / "empty.csv"
    empty.write_text(csv.read_text().splitlines()[0] + "\n")
    plot_learning_curve(empty, tmp_path / "none.png")
    assert not (tmp_path / "none.png").exists()
