"""``snakegait-studio report``: the paper's comparison regenerated, with a progress bar."""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

from studio.view.report import (
    QUICK,
    ReportSettings,
    Timings,
    figure_files,
    load_cases,
    run,
    write_report,
    write_timings,
)


def main_report(
    out: Path, quick: bool, workers: int, address: str | None = None, cases: Path | None = None
) -> int:
    """The report in ``out`` (``quick``: the small settings), its jobs on ``workers`` processes
    or Ray at ``address``, on the cases of the ``cases`` file (default the report's own); a bar
    on stderr, the summary on stdout."""
    settings = replace(QUICK if quick else ReportSettings(), workers=workers, address=address)
    if cases is not None:
        settings = replace(settings, cases=load_cases(cases))
    started = time.monotonic()

    def progress(done: int, total: int, _: str) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(
            f"\rreport: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} jobs, "
            f"{time.monotonic() - started:.0f} s"
        )
        sys.stderr.flush()

    timings: Timings = []
    results = run(settings, progress, timings)
    sys.stderr.write("\n")
    path = write_report(results, settings, out, time.monotonic() - started)
    write_timings(timings, out / "timings.csv")
    busy = sum(seconds for _, seconds in timings)
    slowest = ", ".join(
        f"{label} {seconds:.0f} s" for label, seconds in sorted(timings, key=lambda t: -t[1])[:3]
    )
    print(
        f"wrote {path} and {len(figure_files(out))} figures in {time.monotonic() - started:.0f} s "
        f"({busy:.0f} s of jobs; the slowest: {slowest}; every job in timings.csv)"
    )
    return 0
