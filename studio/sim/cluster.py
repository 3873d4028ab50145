"""Where independent jobs run: worker processes on this machine, or a Ray cluster.

A *pool* here is anything with ``concurrent.futures.Executor``'s ``map`` and ``submit``:
:func:`work_pool` gives a ``ProcessPoolExecutor`` (forkserver: nothing of this process is copied
into the workers) by default, and a :class:`RayPool` when an ``address`` is given — ``"local"``
for a Ray started on this machine for the call, or a running cluster's head
(``ray start --head`` there; ``HOST:6379`` or ``ray://HOST:10001`` here).  The jobs are the same
module-level functions either way, so a result does not depend on where it ran.  Ray is the
optional extra ``snakegait[cluster]``; every node needs the project installed at the same
version.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

from studio.extras import require

LOCAL = "local"  # an address: a Ray instance started on this machine for the call


def connect(address: str | None) -> bool:
    """Join Ray at ``address`` (None or :data:`LOCAL`: start a new one here, never joining a
    stale one a past ``ray start`` left behind), unless this process already has; True when
    this call did (the caller shuts it down).  Usage statistics stay off unless asked for."""
    ray = require("ray")
    if ray.is_initialized():
        return False
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(
        address=address or LOCAL,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
    )
    return True


class RayPool(Executor):
    """``submit`` and ``map`` as Ray tasks.  ``address``: :data:`LOCAL` or a cluster's head;
    ``cpus``: CPUs each task reserves (Ray's ``num_cpus``)."""

    def __init__(self, address: str = LOCAL, cpus: float = 1.0) -> None:
        self.ray = require("ray")
        self._started = connect(address)
        self.cpus = cpus
        self._remote: dict[Callable[..., Any], Any] = {}

    def _task(self, fn: Callable[..., Any]) -> Any:
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(num_cpus=self.cpus)(fn)
        return self._remote[fn]

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = self._task(fn).remote(*args, **kwargs).future()
        return future

    def map(
        self,
        fn: Callable[..., Any],
        *iterables: Iterable[Any],
        timeout: float | None = None,
        chunksize: int = 1,
        buffersize: int | None = None,
    ) -> Iterator[Any]:
        """Every call's result, in order (``chunksize``: ignored, one task per call)."""
        task = self._task(fn)
        refs = [task.remote(*args) for args in zip(*iterables, strict=True)]
        results: list[Any] = self.ray.get(refs, timeout=timeout)
        return iter(results)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if self._started and self.ray.is_initialized():
            self.ray.shutdown()
            self._started = False


def work_pool(
    workers: int, address: str | None = None, start_method: str = "forkserver"
) -> Executor:
    """``workers`` local processes (started by ``start_method``), or a :class:`RayPool` on
    ``address`` (then ``workers`` is Ray's business: every CPU of the cluster).  The local
    workers' BLAS runs on one thread each (:data:`ONE_THREAD`, unless the environment already
    says otherwise): the pool is the parallelism, and two workers each spreading a least-squares
    fit over both cores made an independent top-75 distillation 180 s instead of 45 (the report
    668 s instead of 254).  A top-32 fit is the same to the byte either way; the top-75 one sums
    in another order (the report's K = 75 EELS ratio 0.680 → 0.681)."""
    if address is not None:
        return RayPool(address)
    for name, value in ONE_THREAD.items():  # the workers inherit this process's environment
        os.environ.setdefault(name, value)
    return ProcessPoolExecutor(workers, mp_context=get_context(start_method))


# Thread counts of the BLAS / OpenMP runtimes numpy may load, for worker processes.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
