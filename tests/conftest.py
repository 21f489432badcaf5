"""Shared test setup: headless rendering, one torch thread per process, the suite in parallel, the
expensive fixtures built once, and no Ray left running.

Parallel by default. ``python -m pytest`` runs on pytest-xdist workers (one per core, at most
:data:`MAX_WORKERS`) with ``--dist loadgroup``; ``-n 0`` or ``-p no:xdist`` runs in one process
(for ``--pdb`` and print debugging), ``-n N`` picks the count. Every test that uses an expensive
fixture (:data:`HEAVY_FIXTURES`) is put in that fixture's ``xdist_group``, so the fixture is built
on one worker only (session fixtures are per worker process under xdist).

The fast set: ``python -m pytest -m "not slow"`` leaves out the tests marked ``slow`` (the
``reproduce --preset smoke`` run, the multi-process and Ray equality checks, ...).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# one thread per process: the workers (and the worker processes some tests start) share the cores;
# LP_NUM_THREADS: Mesa's rasteriser too (frames do not depend on it: tests/sim/test_culling.py)
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

#: Most xdist workers the default run starts (each heavy fixture starts 2 processes of its own).
MAX_WORKERS = 4

#: Fixtures too expensive to build twice -> the xdist group of every test that uses them. A test
#: using fixtures of two groups joins them into one (see :func:`pytest_collection_modifyitems`).
#: Keys are ``<where the fixture is defined>::<its name>``: the test file, or for a conftest.py
#: fixture the conftest's folder.
HEAVY_FIXTURES = {
    "tests::table4_tiny": "table4-tiny",  # a three-task preset: minutes, and the ablation scripts on it
    "tests/reproduce/test_smoke.py::smoke": "smoke",  # the smoke preset: minutes
    "tests/evaluation/test_evaluate.py::baselines": "eval-baselines",  # 28 closed-loop trials, 2 workers
    "tests::collected_static_forest": "collected",  # collection on the simulator
    "tests/analysis::ncp_run": "collected",
    "tests/analysis::lstm_run": "collected",
    "tests/analysis::flights": "collected",
    "tests/pipeline/test_end_to_end.py::real_dataset": "pipeline",  # 4 episodes at 64 px
    "tests/training/test_honest_table.py::runs": "honest-table",  # 3 trainings
    "tests/expert/test_pilot.py::static_run": "expert-static",  # an expert flight
    "tests/training/test_train.py::straight_run": "train-straight",  # a 2-epoch training
    "tests/evaluation/test_ood.py::ood_evals": "ood",  # two trainings, every OOD cell flown
    "tests/evaluation/test_task_measures.py::flown": "task-measures",  # chase, hiking, occlusion flights
    "tests/data/test_target_labels_by_task.py::collections": "labels-by-task",  # four collections
}


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config: pytest.Config) -> None:
    """Default to ``-n <cores, at most MAX_WORKERS>`` when xdist is installed and neither ``-n``
    nor ``--pdb`` was given, and to ``--dist loadgroup`` (runs before xdist's own hook)."""
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return
    if config.option.numprocesses is None and not config.getoption("usepdb", False):
        workers = min(_cores(), MAX_WORKERS)
        if workers >= 2:
            config.option.numprocesses = workers
    if config.option.numprocesses and config.option.dist == "no":
        config.option.dist = "loadgroup"
        config.option.loadscopereorder = False  # keep the order of pytest_collection_modifyitems


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node: object) -> None:
    """Tell each xdist worker the controller's ``--dist`` (a worker parses only the command line,
    so a default set by :func:`pytest_cmdline_main` would not reach it)."""
    node.workerinput["dist"] = node.config.option.dist  # type: ignore[attr-defined]


def pytest_configure(config: pytest.Config) -> None:
    workerinput = getattr(config, "workerinput", None)
    if workerinput is not None and workerinput.get("dist") == "loadgroup":
        config.option.loadgroup = True  # the worker sends its tests' xdist groups
    if workerinput is None and getattr(config.option, "numprocesses", None):
        return  # the xdist controller runs no test
    import torch

    torch.set_num_threads(1)


def _group_of(item: pytest.Item) -> set[str]:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return set()
    groups = set()
    for name in item.fixturenames:
        for fixturedef in info.name2fixturedefs.get(name, ()):
            key = f"{fixturedef.baseid}::{name}"
            if key in HEAVY_FIXTURES:
                groups.add(HEAVY_FIXTURES[key])
    return groups


@pytest.hookimpl(tryfirst=True)  # before xdist's, which reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Put each test that uses a heavy fixture into that fixture's xdist group (tests that use
    fixtures of several groups join those groups into one)."""
    parent: dict[str, str] = {}

    def find(g: str) -> str:
        while parent.setdefault(g, g) != g:
            g = parent[g]
        return g

    used = [(item, _group_of(item)) for item in items]
    for _, groups in used:
        first, *rest = sorted(groups) or [""]
        for g in rest:
            parent[find(g)] = find(first)
    for item, groups in used:
        if groups and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(find(min(groups))))
    if hasattr(config, "workerinput"):
        # on xdist workers (the controller hands out work in their collection order): the groups
        # first, costliest first (the order of HEAVY_FIXTURES), then the slow tests, so that no
        # long test is left for the end while the other workers idle
        rank = {g: i for i, g in enumerate(dict.fromkeys(map(find, HEAVY_FIXTURES.values())))}

        def order(item: pytest.Item) -> tuple[int, bool]:
            mark = item.get_closest_marker("xdist_group")
            name = (mark.args[0] if mark.args else mark.kwargs.get("name")) if mark else None
            if name is not None:  # a group keeps its tests in their collection order
                return rank.get(name, len(rank)), False
            return len(rank), item.get_closest_marker("slow") is None

        items.sort(key=order)


@pytest.fixture(scope="session", autouse=True)
def _two_worker_processes_for_the_session() -> Iterator[None]:
    """Every ``workers=2`` job of the session (collections, flights, a preset's stages) runs on
    one pool of 2 processes, started when first used (:func:`causalnav.parallel.worker_pool`):
    a worker's start costs about 5 s of CPU (its imports, then its first world), paid once per
    xdist worker instead of at every call. Tests of fresh pools set up their own."""
    from causalnav.parallel import worker_pool

    with worker_pool(2):
        yield


@pytest.fixture(autouse=True)
def _no_ray_left_running() -> Iterator[None]:
    """A test that starts Ray (``ray_address="local"``) shuts it down when it ends, so no idle
    Ray workers use the cores for the rest of the run."""
    yield
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        ray.shutdown()


def _digests(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (relative path -> hex digest)."""
    import hashlib

    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@contextmanager
def _read_only(root: Path, what: str) -> Iterator[None]:
    """Fail when the block ends with any file under ``root`` changed, added or removed (``what``
    names the shared fixture in the message)."""
    before = _digests(root)
    yield
    after = _digests(root)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    assert not changed, f"a test changed the shared {what} {root}: {changed[:10]} (copy it first)"


@pytest.fixture(scope="session")
def collected_static_forest(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """2 expert episodes collected on the simulator (static task, forest, seed 3, 32 px, clear, 1
    worker): one train, one val, no test split. Shared by the analysis and the collection tests,
    so read-only: a test that changes it must copy it first (checked when the session ends)."""
    from causalnav.data.collect import CollectConfig, collect

    out = tmp_path_factory.mktemp("collected") / "static-forest"
    path = collect(CollectConfig(task="static", world="forest", episodes=2, seed=3, image_size=32,
                                 weather="clear", out=out, workers=1, progress=False))
    with _read_only(path, "dataset"):
        yield path


#: table4 at tiny sizes: every task (static at 5 episodes, the others at 4), two families, one
#: epoch, one trial per cell (the ten cells and the out-of-distribution set).
TABLE4_TINY = {"episodes = 300": "episodes = 4", "task_episodes = { chase = 100, hiking = 60 }": "task_episodes = { static = 5 }",
               "image_size = 64": "image_size = 32", 'models = ["ncp", "lstm", "odernn", "ctgru", "cnn"]': 'models = ["ncp", "cnn"]',
               "epochs = 4": "epochs = 1", "window = 64": "window = 16", "stride = 16": "stride = 8", "trials = 30": "trials = 1",
               "frames = 6": "frames = 1", "attention_frames = 100": "attention_frames = 4",
               'weathers = ["clear", "fog"]': 'weathers = ["clear"]'}


@pytest.fixture(scope="session")
def table4_tiny(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The table4 preset's results folder at :data:`TABLE4_TINY` sizes (every stage run for real).
    Shared by the preset's tests and the ablation scripts' tests, so read-only: a test that
    changes it must copy it first (checked when the session ends)."""
    from importlib import resources

    from causalnav.reproduce import load_preset, reproduce

    text = resources.files("causalnav.reproduce").joinpath("presets/table4.toml").read_text()
    for old, new in TABLE4_TINY.items():
        assert old in text, old
        text = text.replace(old, new)
    root = tmp_path_factory.mktemp("table4")
    (root / "tiny.toml").write_text(text.replace('name = "table4"', 'name = "table4-tiny"'))
    out = reproduce(load_preset(root / "tiny.toml"), root / "results", progress=False).out
    with _read_only(out, "table4 results"):
        yield out
