"""``causalnav reproduce``: every stage in order, from nothing to the report.

Stages (:data:`STAGES`), each reading what the one before wrote under ``OUT``::

    OUT/preset.toml                the preset this folder belongs to (a rerun must match it)
    OUT/data/<task>-<world>-yaw-<rule>/        collect     (one dataset per task x world x yaw)
    OUT/data/.../relabel/avoid/                collect     (with [train] label = "avoid": its labels)
    OUT/runs/yaw-<rule>/<task>-<world>/<model>/seed<k>/  train
    OUT/tables/validation-yaw-<rule>.md|csv    validation table (with the best constant)
    OUT/evals/...                              closed loop, both protocols, baselines
    OUT/dagger/<task>-<world>/<model>/seed<k>/ DAgger rounds of the free-protocol runs (if any)
    OUT/analysis/...                           saliency, attention, causal coefficients
    OUT/report/report.html, report.md          the report
    OUT/timings.json                           seconds per stage (this run and all runs)

Everything a stage finished is reused on a rerun (datasets and evaluations resume trial by trial,
runs epoch by epoch), so an interrupted ``reproduce`` continues where it stopped. A live view
shows the stage, how far it is and an ETA.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError
from causalnav.files import write_atomic

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib
from causalnav.reproduce.preset import PROTOCOL_OF_YAW, Preset

STAGES = ("collect", "train", "validation", "evaluate", "dagger", "analysis", "report")
PRESET_FILE, TIMINGS_FILE = "preset.toml", "timings.json"
#: Cells of these tasks are flown by runs trained on the task after the arrow.
TRAINED_ON = {"occlusion": "static", "static-detour": "static", "static-far": "static"}


@dataclass(frozen=True)
class DatasetPlan:
    task: str
    world: str
    yaw: str
    path: Path

    @property
    def protocol(self) -> str:
        return PROTOCOL_OF_YAW[self.yaw]


@dataclass(frozen=True)
class RunPlan:
    dataset: DatasetPlan
    model: str
    seed: int
    root: Path  # the runs root given to train (the run goes to root/<task>-<world>/<model>/seed<k>)

    @property
    def path(self) -> Path:
        return self.root / f"{self.dataset.task}-{self.dataset.world}" / self.model / f"seed{self.seed}"


@dataclass
class Plan:
    """What a preset makes under ``out``."""

    preset: Preset
    out: Path
    datasets: list[DatasetPlan] = field(default_factory=list)
    runs: list[RunPlan] = field(default_factory=list)

    @classmethod
    def of(cls, preset: Preset, out: Path) -> Plan:
        plan = cls(preset, out)
        d = preset.data
        plan.datasets = [DatasetPlan(t, w, y, out / "data" / f"{t}-{w}-yaw-{y}")
                         for y in d.yaw for w in d.worlds for t in d.tasks]
        plan.runs = [RunPlan(ds, m, s, out / "runs" / f"yaw-{ds.yaw}")
                     for ds in plan.datasets for m in preset.train.models
                     for s in preset.train.seeds_for(ds.task)]
        return plan

    def evaluations(self, ray_address: str | None = None) -> list[Any]:
        """One EvalConfig per protocol x world x cell group (the runs of the cell's task + the
        baselines), and one per intervention on the static cells; the ``ood`` cells are flown by
        the same runs, in the world their name gives (``static-clear@neighborhood``) or their own."""
        from causalnav.evaluation import EvalConfig
        from causalnav.evaluation.cells import resolve_cells
        from causalnav.evaluation.ood import cells_by_world

        e = self.preset.evaluate
        # (cell, the world it is flown in: "" for the runs' own)
        cells = [(c, "") for c in resolve_cells(e.cells)]
        ood = [(c, w) for w, names in (cells_by_world(e.ood, "") if e.ood else {}).items()
               for c in resolve_cells(names) if (c, w) not in cells]
        cells += ood
        configs = []
        for yaw in self.preset.data.yaw:
            protocol = PROTOCOL_OF_YAW[yaw]
            for world in self.preset.data.worlds:
                for cell, where in cells:
                    task = TRAINED_ON.get(cell.task, cell.task)
                    runs = [str(r.path) for r in self.runs if (r.dataset.yaw, r.dataset.world, r.dataset.task)
                            == (yaw, world, task)
                            and not (e.ood_seeds and (cell, where) in ood and r.seed not in e.ood_seeds)]
                    pilots = tuple(runs) + tuple(e.baselines)
                    if not pilots:
                        continue
                    common = {"cells": (cell.name,), "world": where or world, "protocol": protocol,
                              "trials": e.trials, "seed": self.preset.seed, "workers": e.workers,
                              "out": self.out / "evals", "ray_address": ray_address, "progress": False,
                              "target_size": self.preset.data.target_size}
                    configs.append(EvalConfig(pilots=pilots, video=e.video, **common))
                    if cell.task == "static" and cell.weather == "Clear-v0" and not where:
                        configs += [EvalConfig(pilots=pilots, intervention=i, **common) for i in e.interventions]
        return configs


@dataclass
class Result:
    """What :func:`reproduce` made: the report and the seconds of each stage."""

    out: Path
    report: Path | None
    seconds: dict[str, float]
    total_seconds: dict[str, float]


class LiveView:
    """One rich progress bar per stage (its unit: episodes, epochs, trials, items); no bars when
    disabled (its :meth:`log` lines then go to stderr). The stages' own bars are off while it shows."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._progress: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> LiveView:
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(TextColumn("[bold]{task.description:<34}"), BarColumn(),
                                      MofNCompleteColumn(), TextColumn("{task.fields[unit]}"),
                                      TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
            self._progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)

    def stage(self, name: str, total: int, unit: str) -> Callable[[int], None]:
        """Start a stage's bar; return ``advance(n)``."""
        if self._progress is None:
            return lambda n=1: None
        task = self._progress.add_task(f"{STAGES.index(name) + 1}/{len(STAGES)} {name}", total=max(total, 1), unit=unit)
        self._tasks[name] = task
        return lambda n=1: self._progress.advance(task, n)

    def done(self, name: str) -> None:
        if self._progress is not None and name in self._tasks:
            task = self._tasks[name]
            self._progress.update(task, completed=self._progress.tasks[task].total)

    def log(self, text: str) -> None:
        """A line the user should see (e.g. an analysis skipped): above the bars, or on stderr
        when they are off."""
        if self._progress is not None:
            self._progress.console.print(text)
        else:
            print(text, file=sys.stderr, flush=True)


def check_out(out: Path, preset: Preset) -> None:
    """Refuse an ``out`` holding another preset's results; record the preset in a new one."""
    from causalnav.reproduce.preset import preset_from_dict

    stored = out / PRESET_FILE
    text = preset.to_toml()
    if stored.is_file():
        written = stored.read_text()
        # compared as presets, so that keys added since (at their defaults) still match; the
        # description is prose (its sizes and time, edited as they are measured), not the experiment
        try:
            same = replace(preset_from_dict(tomllib.loads(written), str(stored)),
                           description=preset.description) == preset
        except (ConfigError, tomllib.TOMLDecodeError):
            same = False
        if not same:
            raise ConfigError(
                f"{out} holds the results of another preset (its {PRESET_FILE} differs from preset "
                f"{preset.name!r}); continue them with `causalnav reproduce --preset {stored} --out {out}`, "
                "or start anew in another --out folder")
        if written != text:
            stored.write_text(text)  # the same experiment: the folder records today's wording
        return
    if out.exists() and any(p.name != PRESET_FILE for p in out.iterdir()):
        raise ConfigError(f"{out} is not empty and holds no {PRESET_FILE}: choose a new or empty --out")
    out.mkdir(parents=True, exist_ok=True)
    stored.write_text(text)


class _Timings:
    """This run's seconds per stage in ``timings.json``: its entry is written when the run starts
    and again after every stage, so a run that is killed (not only one whose stage fails) keeps
    the time of every stage it finished."""

    def __init__(self, out: Path) -> None:
        self.path = out / TIMINGS_FILE
        self.stored = json.loads(self.path.read_text()) if self.path.is_file() else {"runs": []}
        self.before = dict(self.stored.get("total_seconds", {}))
        self.seconds: dict[str, float] = {}
        self.stored["runs"].append({"seconds": self.seconds, "finished": None})

    def totals(self) -> dict[str, float]:
        """Seconds per stage over every earlier run into the folder plus this one."""
        total = dict(self.before)
        for k, v in self.seconds.items():
            total[k] = total.get(k, 0.0) + v
        return total

    def save(self, finished: bool = False) -> dict[str, float]:
        if finished:
            self.stored["runs"][-1]["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        self.stored["total_seconds"] = self.totals()
        write_atomic(self.path, json.dumps(self.stored, indent=1) + "\n")
        return self.stored["total_seconds"]

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start
            self.save()


# ------------------------------------------------------------------------------------ stages
def stage_collect(plan: Plan, view: LiveView, ray_address: str | None) -> None:
    """Collect every dataset (resumes episode by episode); with ``[train] label = "avoid"`` also
    relabel each one (:func:`causalnav.data.relabel.relabel`, resumable, counted in this stage's
    seconds), since ``train --label avoid`` reads labels computed into the dataset."""
    from causalnav.data.collect import CollectConfig, collect
    from causalnav.data.manifest import read_manifest

    d = plan.preset.data
    advance = view.stage("collect", sum(d.episodes_for(ds.task) for ds in plan.datasets), "episodes")
    for ds in plan.datasets:
        done = len(read_manifest(ds.path).episodes or {}) if (ds.path / "manifest.json").is_file() else 0
        advance(done)
        collect(CollectConfig(task=ds.task, world=ds.world, episodes=d.episodes_for(ds.task), seed=plan.preset.seed,
                              image_size=d.image_size, weather=d.weather, out=ds.path, workers=d.workers,
                              expert={"yaw": ds.yaw}, ray_address=ray_address, progress=False,
                              noise=d.noise, noise_hold=d.noise_hold, start_yaw_offset=d.start_yaw_offset,
                              target_size=d.target_size),
                on_result=lambda _r: advance(1))
        if plan.preset.train.label == "avoid":  # the label train reads: computed from the stored states
            from causalnav.data.relabel import relabel

            relabel(ds.path, "avoid")  # resumes: episodes already relabelled are kept
    view.done("collect")


def stage_train(plan: Plan, view: LiveView, devices: int, strategy: str | None) -> None:
    import lightning.pytorch as pl

    from causalnav.training import TrainConfig, train

    t = plan.preset.train
    advance = view.stage("train", len(plan.runs) * t.epochs, "epochs")

    class Epochs(pl.Callback):
        def on_train_epoch_end(self, trainer: pl.Trainer, module: pl.LightningModule) -> None:
            advance(1)

    parallel = t.workers > 1 and devices == 1 and strategy is None
    pending = []
    for run in plan.runs:
        summary = run.path / "summary.json"
        if summary.is_file() and json.loads(summary.read_text()).get("finished"):
            advance(t.epochs)
            continue
        kwargs: dict[str, Any] = {"devices": devices}
        if strategy is not None:
            kwargs["strategy"] = strategy
        if parallel:
            kwargs["threads"] = 1  # one core per run: the runs share the machine
        config = TrainConfig(model=run.model, data=str(run.dataset.path), seed=run.seed, epochs=t.epochs,
                             window=t.window, stride=t.stride, batch_size=t.batch_size,
                             out=str(run.root), progress_bar=False, label=t.label,
                             model_overrides=t.settings, augment=t.augment, val_stride=t.val_stride or None,
                             **kwargs)
        done_epochs = 0
        if summary.is_file():
            done_epochs = (json.loads(summary.read_text()).get("last_epoch") or -1) + 1
        advance(done_epochs)
        if parallel:
            pending.append((config, t.epochs - done_epochs))
        else:
            train(config, callbacks=[Epochs()])
    if pending:
        _train_in_processes(pending, t.workers, advance)
    view.done("train")


def _train_in_processes(pending: list[tuple[Any, int]], workers: int, advance: Callable[[int], None]) -> None:
    """Train ``pending`` (config, epochs left) on ``workers`` spawned processes, in plan order;
    each run's epochs count when it finishes. The first failure stops the stage with its error
    (the runs already finished are kept; a rerun resumes the others)."""
    import multiprocessing
    from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait

    from causalnav.training import train

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(train, config): left for config, left in pending}
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, return_when=FIRST_EXCEPTION)
            for future in done:
                if future.exception() is not None:
                    for other in remaining:
                        other.cancel()
                    raise future.exception()
                advance(futures[future])


def stage_validation(plan: Plan, view: LiveView) -> list[Path]:
    from causalnav.training.validation_table import build_validation_table

    advance = view.stage("validation", len(plan.preset.data.yaw), "tables")
    written = []
    for yaw in plan.preset.data.yaw:
        table = build_validation_table(plan.out / "runs" / f"yaw-{yaw}")
        md, csv = table.write(plan.out / "tables" / f"yaw-{yaw}")
        written += [md, csv]
        advance(1)
    return written


def stage_evaluate(plan: Plan, view: LiveView, ray_address: str | None) -> None:
    from causalnav.evaluation import read_records
    from causalnav.evaluation.cells import resolve_cells
    from causalnav.evaluation.evaluate import cell_folder, evaluate_all, flown_as, resolve_pilot

    configs = plan.evaluations(ray_address)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the protocol/task matches by construction here
        folders: dict[Path, int] = {}  # each folder once: a protocol-free baseline serves both protocols
        for config in configs:
            for spec in config.pilots:
                protocol, cell = flown_as(spec, config.protocol, resolve_cells(config.cells)[0])
                pilot = resolve_pilot(spec, None, config.protocol)
                folders.setdefault(cell_folder(config.out, pilot, protocol, config.world_kind, cell,
                                               config.intervention), config.trials)
        advance = view.stage("evaluate", sum(folders.values()), "trials")
        advance(sum(min(len(read_records(f)), n) for f, n in folders.items()))
        # every cell's trials at once: the workers never wait for the last trial of a cell
        evaluate_all(configs, on_record=lambda _r: advance(1))
    view.done("evaluate")


def dagger_configs(plan: Plan, ray_address: str | None = None) -> list[Any]:
    """One DaggerConfig per run trained on ``velocity`` data (``[dagger] rounds > 0``)."""
    from causalnav.dagger import DaggerConfig
    from causalnav.evaluation.cells import resolve_cells

    g, e = plan.preset.dagger, plan.preset.evaluate
    if g.rounds == 0:
        return []
    configs = []
    for run in plan.runs:
        if run.dataset.protocol != "free":
            continue
        cells = tuple(c.name for c in resolve_cells(e.cells)
                      if TRAINED_ON.get(c.task, c.task) == run.dataset.task)
        if not cells:
            continue
        out = plan.out / "dagger" / f"{run.dataset.task}-{run.dataset.world}" / run.model / f"seed{run.seed}"
        configs.append(DaggerConfig(
            run=str(run.path), out=out, rounds=g.rounds, episodes=g.episodes, protocol="free",
            world=run.dataset.world, data=str(run.dataset.path), workers=e.workers, ray_address=ray_address,
            seed=plan.preset.seed, beta=g.beta, beta_decay=g.beta_decay, hold_s=g.hold, epochs=g.epochs,
            eval_trials=e.trials, eval_seed=plan.preset.seed, eval_cells=cells, progress=False))
    return configs


def stage_dagger(plan: Plan, view: LiveView, ray_address: str | None) -> None:
    from causalnav.dagger import dagger

    configs = dagger_configs(plan, ray_address)
    if not configs:
        return
    advance = view.stage("dagger", len(configs) * plan.preset.dagger.rounds, "rounds")
    for config in configs:
        done = sum((config.out / f"round-{k}" / "summary.json").is_file() for k in range(1, config.rounds + 1))
        advance(done)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the protocol/task matches by construction here
            dagger(config)
        advance(config.rounds - done)
    view.done("dagger")


def reproduce(preset: Preset, out: Path, *, ray_address: str | None = None, devices: int = 1,
              strategy: str | None = None, progress: bool = True) -> Result:
    """Run (or continue) every stage of ``preset`` into ``out``; return the report's path and the
    seconds of each stage. A stage that fails stops the run with its error; what finished stays."""
    import logging

    from causalnav.parallel import worker_pool
    from causalnav.reproduce.stages import stage_analysis, stage_report

    out = Path(out)
    check_out(out, preset)
    plan = Plan.of(preset, out)
    timings = _Timings(out)
    seconds = timings.seconds
    report = None
    # Lightning's per-run notices (accelerators, tips, checkpoint restores) would scroll the live
    # view away; warnings still show
    import lightning.pytorch  # noqa: F401  (its import sets its loggers to INFO: import it first)

    quiet = [logging.getLogger(n) for n in ("lightning", "lightning.pytorch", "lightning.fabric")]
    levels = [q.level for q in quiet]
    for q in quiet:
        q.setLevel(logging.WARNING)
    try:
        with LiveView(progress) as view:
            with timings.stage("collect"), worker_pool(preset.data.workers):  # one start per stage
                stage_collect(plan, view, ray_address)
            with timings.stage("train"):
                stage_train(plan, view, devices, strategy)
            with timings.stage("validation"):
                stage_validation(plan, view)
            with timings.stage("evaluate"), worker_pool(preset.evaluate.workers):
                stage_evaluate(plan, view, ray_address)
            with timings.stage("dagger"), worker_pool(preset.evaluate.workers if dagger_configs(plan) else 1):
                stage_dagger(plan, view, ray_address)  # 0 s when the preset has no [dagger] rounds
            with timings.stage("analysis"):
                stage_analysis(plan, view)
            with timings.stage("report"):
                report = stage_report(plan, view, dict(seconds), timings.totals())
    finally:
        for q, lv in zip(quiet, levels, strict=True):
            q.setLevel(lv)
        total = timings.save(finished=True)  # also when a stage failed: what it took stays known
    return Result(out, report, seconds, total)
