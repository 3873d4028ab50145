"""studio.sim.cluster: local worker processes run their BLAS on one thread each."""

from __future__ import annotations

import os

import pytest

from studio.sim.cluster import ONE_THREAD, work_pool


def test_local_workers_run_blas_on_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ONE_THREAD:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # a user's own setting stays
    with work_pool(2, start_method="spawn") as pool:  # os.getenv runs in the worker
        seen = dict(zip(ONE_THREAD, pool.map(os.getenv, ONE_THREAD), strict=True))
    assert seen == {"OMP_NUM_THREADS": "3", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
