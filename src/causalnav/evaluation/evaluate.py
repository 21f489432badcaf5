"""Closed-loop evaluation: fly pilots through cells, trial by trial, into an evaluation folder.

:func:`evaluate` flies every pilot of an :class:`~causalnav.evaluation.config.EvalConfig` in
every cell (a task under a weather, in one world) for ``trials`` trials and writes one sub-folder
per pilot x protocol x world x cell (see :mod:`causalnav.evaluation.folders`). The concerns live
apart: the config, seeds and jobs in :mod:`~causalnav.evaluation.config`, the folders and
records in :mod:`~causalnav.evaluation.folders`, the worker's trial in
:mod:`~causalnav.evaluation.trial`, and this driver, which resolves the pilots, opens the cell
folders, sends the trials to the workers (:func:`causalnav.parallel.run_jobs`) and files the
records as they land.

A finished pilot x cell is reused on a rerun; the same one with other settings is refused. An
interrupted evaluation resumes from ``episodes.jsonl``. Records do not depend on the number of
workers or on Ray.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError
from causalnav.evaluation.cells import resolve_cells
from causalnav.evaluation.config import (
    BLIND_IMAGE_SIZE,
    EVAL_SEED_OFFSET,
    EVAL_STREAM,
    EVAL_WORLD_OFFSET,
    EvalConfig,
    PilotSpec,
    TrialJob,
    resolve_pilot,
    trial_seeds,
)
from causalnav.evaluation.folders import (
    RECORD_COLUMNS,
    RECORDS_FILE,
    SETTINGS_FILE,
    TABLE_FILE,
    append_record,
    cell_folder,
    cell_settings,
    flights_writer,
    flown_as,
    full_record,
    open_cell,
    read_records,
    write_table,
)
from causalnav.evaluation.trial import fly_trial
from causalnav.parallel import run_jobs

__all__ = ["BLIND_IMAGE_SIZE", "EVAL_SEED_OFFSET", "EVAL_STREAM", "EVAL_WORLD_OFFSET", "RECORDS_FILE",
           "RECORD_COLUMNS", "SETTINGS_FILE", "TABLE_FILE", "EvalConfig", "PilotSpec", "TrialJob",
           "cell_folder", "cell_settings", "evaluate", "evaluate_all", "flown_as", "fly_trial", "read_records",
           "resolve_pilot", "trial_seeds", "write_table"]


def evaluate(config: EvalConfig, on_record: Callable[[dict[str, Any]], None] | None = None) -> Path:
    """Fly every pilot x cell of ``config`` (reusing and resuming what ``config.out`` holds);
    return the evaluation folder. ``on_record`` sees each trial's record as it lands."""
    evaluate_all([config], on_record)
    return config.out


def evaluate_all(configs: Sequence[EvalConfig], on_record: Callable[[dict[str, Any]], None] | None = None) -> None:
    """:func:`evaluate` for several configs at once: their trials go to the workers as one set
    (no worker waits for the last trial of one config before the next starts). The configs
    share their workers and Ray address (the first config's); a folder that two of them name
    (a protocol-free baseline) is flown once for both."""
    from causalnav.data.manifest import EpisodeEntry
    from causalnav.evaluation.progress import EvalProgress

    if not configs:
        return
    first = configs[0]
    jobs: list[TrialJob] = []
    folders: dict[str, tuple[dict[int, dict[str, Any]], dict[str, Any]]] = {}
    flights: dict[str, Any] = {}
    trials: dict[str, int] = {}
    for config in configs:
        jobs += _plan(config, folders, flights, trials)
    with EvalProgress(total=sum(trials.values()), done=sum(len(d) for d, _ in folders.values()),
                      enabled=first.progress) as progress:
        for folder, (done, _) in folders.items():
            if len(done) >= trials[folder]:
                write_table(Path(folder), done)
        for result in run_jobs(fly_trial, _ordered(jobs), first.workers, first.ray_address):
            job_folder = Path(result.pop("folder"))
            done, settings = folders[str(job_folder)]
            record = full_record(settings, result)
            if "flight" in result:
                flight = result.pop("flight")
                writer = flights[str(job_folder)]
                entry = EpisodeEntry.from_dict(flight["entry"])
                if entry.slot not in writer.finished_slots:
                    writer.record(entry, tuple(flight["image_size"]))
            append_record(job_folder / RECORDS_FILE, record)
            done[record["trial"]] = record
            progress.update(record)
            if on_record is not None:
                on_record(record)
            if record["reason"] == "no-placement":
                raise ConfigError(
                    f"{job_folder}: trial {record['trial']} found no valid {settings['task']!r} scenario in "
                    f"{settings['max_attempts']} attempts; try another --seed or --world, or raise --max-attempts")
            if len(done) >= trials[str(job_folder)]:
                write_table(job_folder, done)


def _plan(config: EvalConfig, folders: dict[str, tuple[dict[int, dict[str, Any]], dict[str, Any]]],
          flights: dict[str, Any], trials: dict[str, int]) -> list[TrialJob]:
    """Open the cell folders of ``config`` (adding to ``folders``, ``flights`` and ``trials``,
    which several configs share) and return the trials still to fly."""
    cells = resolve_cells(config.cells)
    pilots = [resolve_pilot(p, config.image_size, config.protocol) for p in config.pilots]
    if len({p.key for p in pilots}) != len(pilots):
        raise ConfigError(f"the same pilot is given twice: {[p.key for p in pilots]}; two runs of one "
                          "model, seed, task and world share a folder name: evaluate them into "
                          "separate --out folders")
    jobs: list[TrialJob] = []
    for pilot in pilots:
        for asked in cells:
            protocol, cell = flown_as(pilot.spec, config.protocol, asked)
            folder = cell_folder(config.out, pilot, protocol, config.world_kind, cell,
                                 config.intervention)
            name = cell.name + (f"+{config.intervention}" if config.intervention else "")
            asked_name = asked.name + (f"+{config.intervention}" if config.intervention else "")
            settings = {**cell_settings(config, pilot, cell), "protocol": protocol,
                        "stands_for": [asked_name], "protocols_for": [config.protocol]}
            if str(folder) in folders:  # one flight serves several asked cells
                stored = folders[str(folder)][1]
                for key, value in (("stands_for", asked_name), ("protocols_for", config.protocol)):
                    stored[key] = sorted(set(stored[key]) | {value})
                open_cell(folder, stored)
                continue
            assert name == settings["cell"]
            done = open_cell(folder, settings)
            folders[str(folder)] = (done, settings)
            trials[str(folder)] = config.trials
            if config.video:
                flights[str(folder)] = flights_writer(folder, min(config.video, config.trials),
                                                       pilot.image_size)
            jobs += [TrialJob(str(folder), pilot.spec, config.protocol, config.env_id, cell.task,
                              cell.weather, pilot.image_size, config.seed, k, config.max_attempts,
                              config.time_limit_s, k < config.video, config.intervention,
                              config.intervention_s, config.task_options(cell.task))
                     for k in range(config.trials) if k not in done]
    return jobs


def _ordered(jobs: list[TrialJob]) -> list[TrialJob]:
    """Trials of every cell interleaved (trial 0 of each cell first): partial results of an
    interrupted run cover every cell."""
    return sorted(jobs, key=lambda j: (j.trial, j.folder))
