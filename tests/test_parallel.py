"""``causalnav.parallel``: jobs on worker processes, and a pool kept open across calls."""

from __future__ import annotations

import os

import pytest

from causalnav.errors import ConfigError
from causalnav.parallel import run_jobs, worker_pool

SELF = ["/proc/self"] * 8  # os.readlink("/proc/self") is the pid of the process that runs it


def test_within_a_worker_pool_every_call_runs_on_the_same_processes(monkeypatch: pytest.MonkeyPatch) -> None:
    import causalnav.parallel

    monkeypatch.setattr(causalnav.parallel, "_POOL", [])  # outside the suite's own pool (conftest.py)
    with worker_pool(2):
        first = set(run_jobs(os.readlink, SELF, workers=2))
        second = set(run_jobs(os.readlink, SELF, workers=2))
        alone = set(run_jobs(os.readlink, SELF, workers=1))  # another count: not the pool's
    assert len(first | second) <= 2 and str(os.getpid()) not in first | second
    assert alone == {str(os.getpid())}
    fresh = set(run_jobs(os.readlink, SELF, workers=2))  # after the block: new processes
    assert not fresh & (first | second)
    with worker_pool(2):
        outer = set(run_jobs(os.readlink, SELF, workers=2))
        with worker_pool(2):  # nested, the same count: the outer pool serves
            inner = set(run_jobs(os.readlink, SELF, workers=2))
        after = set(run_jobs(os.readlink, SELF, workers=2))  # the outer pool is still open
    assert len(outer | inner | after) <= 2


def test_a_worker_pool_takes_a_valid_worker_count() -> None:
    with pytest.raises(ConfigError, match=r"workers=0"), worker_pool(0):
        pass


def test_a_worker_runs_torch_and_mesa_on_one_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    """Unless the user set them, a worker process caps Mesa's rasteriser and torch's OpenMP/MKL
    pools at one thread each: the workers already take a core each."""
    import causalnav.parallel

    monkeypatch.setattr(causalnav.parallel, "_POOL", [])  # new processes, which see this environment
    names = ["LP_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"]
    for name in names:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # the user's own setting stays
    with worker_pool(2):
        values = list(run_jobs(os.getenv, names, workers=2))
    assert sorted(values) == ["1", "1", "3"]


def _niceness(_job: int) -> int:
    return os.nice(0)


@pytest.mark.slow
def test_a_local_ray_instance_runs_its_workers_at_our_priority(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ray's default (nice 15) starves its workers whenever anything else uses the cores."""
    monkeypatch.delenv("RAY_worker_niceness", raising=False)
    assert set(run_jobs(_niceness, [0, 1], workers=2, ray_address="local")) == {os.nice(0)}
