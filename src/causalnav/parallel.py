"""Independent jobs (collection slots, evaluation trials) on worker processes or a Ray cluster.

:func:`run_jobs` yields each job's result as it completes. ``workers == 1`` runs in this
process; more use a ``ProcessPoolExecutor`` with the "spawn" context (no fork of a process that
holds an OpenGL context); ``ray_address`` runs them as Ray tasks instead: ``"local"`` starts a
Ray instance on this machine, anything else is a cluster address (``ray.init(address=...)``).
Results carry their own job index, so the order of completion never matters to the caller.

Starting a worker costs seconds (Python, torch and MuJoCo imports, then its first world), and a
worker's caches (its envs, compiled worlds and pilots) pay off over many jobs: within
:func:`worker_pool`, every :func:`run_jobs` call with that number of workers sends its jobs to the
same processes (a pipeline stage that evaluates cell after cell starts its workers once).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any, TypeVar

from causalnav.errors import ConfigError

J = TypeVar("J")
R = TypeVar("R")

#: Most worker processes one machine is asked for.
MAX_WORKERS = 256
#: The pool :func:`worker_pool` holds open: (number of workers, pool).
_POOL: list[tuple[int, ProcessPoolExecutor]] = []


def check_workers(workers: object) -> int:
    """``workers`` as an int in 1..MAX_WORKERS, else ``ConfigError``."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"workers={workers!r}; use 1..{MAX_WORKERS} processes")
    return workers


def run_jobs(fn: Callable[[J], R], jobs: Sequence[J], workers: int = 1,
             ray_address: str | None = None) -> Iterator[R]:
    """``fn(job)`` for every job (``fn`` a module-level function, jobs picklable), yielded as
    they complete; pending jobs are cancelled when the caller stops early or one raises."""
    if ray_address:
        yield from _run_ray(fn, jobs, ray_address, workers)
        return
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            yield fn(job)
        return
    if _POOL and _POOL[-1][0] == workers:
        yield from _submit(_POOL[-1][1], fn, jobs)
        return
    with _new_pool(min(workers, len(jobs))) as pool:
        yield from _submit(pool, fn, jobs)


@contextmanager
def worker_pool(workers: int) -> Iterator[None]:
    """Within the block, :func:`run_jobs` with ``workers`` processes reuses one pool of them
    (started on entry, shut down on exit); other worker counts and Ray are not affected. Within a
    block of the same count, the outer block's pool serves (a stage inside a longer job starts
    no processes of its own)."""
    workers = check_workers(workers)
    if workers == 1 or (_POOL and _POOL[-1][0] == workers):
        yield
        return
    with _new_pool(workers) as pool:
        _POOL.append((workers, pool))
        try:
            yield
        finally:
            _POOL.pop()


def _new_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_one_render_thread)


def _submit(pool: ProcessPoolExecutor, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
    pending: set[Future[R]] = {pool.submit(fn, job) for job in jobs}
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        for fut in pending:
            fut.cancel()


def _one_render_thread() -> None:
    """Worker start-up: Mesa's software rasteriser draws on one thread unless the user said
    otherwise (``LP_NUM_THREADS``), and so do torch's OpenMP/MKL pools (``OMP_NUM_THREADS``,
    ``MKL_NUM_THREADS``: read when the worker first imports torch, after this). The workers
    already take one core each; more threads per worker would only compete with the other
    workers. Frames do not depend on it (tested), nor do records (a trial sets one torch thread
    itself, :func:`causalnav.evaluation.trial.fly_trial`)."""
    import os

    for var in ("LP_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _run_ray(fn: Callable[[J], R], jobs: Sequence[J], address: str, workers: int) -> Iterator[R]:
    try:
        import ray  # type: ignore[import-not-found]
    except ImportError as err:
        raise ConfigError(
            f"--ray-address {address!r} needs Ray, which is not installed: "
            "pip install -e '.[cluster]' (or pip install 'ray[default]')"
        ) from err
    kwargs: dict[str, Any] = {"ignore_reinit_error": True, "include_dashboard": False,
                              "log_to_driver": False}
    if address == "local":
        kwargs["num_cpus"] = workers
        # Ray starts its workers at nice 15; on a machine that is busy with anything else (another
        # job, the test suite) they then get a few percent of a core: the first trial on a local
        # instance took 74 s instead of 7 (2026-12-22, 2 cores busy with a training run). The local
        # instance's workers run at this process's priority, as --workers' processes do.
        os.environ.setdefault("RAY_worker_niceness", str(os.nice(0)))
    try:
        ray.init(address=address, **kwargs)
    except ConnectionError as err:
        raise ConfigError(f"no Ray cluster answers at {address!r} ({err}); start one with "
                          "`ray start --head` or use --ray-address local") from err
    remote = ray.remote(num_cpus=1)(fn)
    refs = [remote.remote(job) for job in jobs]
    try:
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in refs:
            ray.cancel(ref)
