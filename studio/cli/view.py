"""``snakegait-studio view``: a run as a rerun recording, and the viewer on it."""

from __future__ import annotations

import subprocess
from pathlib import Path

from studio.view.recording import load_run, rerun_command, write_recording


def main_view(run: Path, out: Path, robot: str | None, spawn: bool) -> int:
    """Write ``run`` (a rollout, an onboard log directory or a demo folder) to ``out`` and say
    what it holds; ``spawn``: open the viewer on it."""
    data = load_run(run, robot)
    write_recording(data, out)
    print(
        f"view: {data.source}: {data.t.size} rows ({data.t[-1]:.1f} s), {len(data.events)} "
        f"events -> {out} ({out.stat().st_size / 1e6:.2f} MB)"
    )
    if spawn:
        subprocess.Popen([rerun_command(), str(out)])  # the viewer outlives this command
    return 0
