"""Closed-loop evaluation: fly pilots through cells, trial by trial, into an evaluation folder.

:func:`evaluate` flies every pilot of an :class:`EvalConfig` in every cell (a task under a
weather, in one world) for ``trials`` trials and writes one sub-folder per pilot x protocol x
world x cell::

    OUT/<pilot>/<protocol>/<world>/<cell>/
        settings.json     what identifies the results (pilot and its checkpoint, cell, seeds, ...)
        episodes.jsonl    one record per finished trial, appended as trials finish (resume)
        episodes.csv      all records sorted by trial, once the cell is complete
        videos/           the first ``video`` flights, annotated (mp4)
        flights/          the same flights as a dataset folder (``causalnav explain`` reads it)

Seeds: trial ``k``, attempt ``j`` flies episode seed ``2**32 + s`` in world ``2**31 + w`` with
``(s, w)`` drawn from ``SeedSequence([seed, k, j, EVAL_STREAM])`` (a backend without procedural
worlds, AirSim, has one map: there the seed only places the start). Collection seeds are uint32 and
collection worlds derive 31-bit seeds, so evaluation starts and worlds are disjoint from every
collection's by construction; the same ``seed`` gives the same worlds and starts to every
pilot. An attempt whose task placement fails (no valid target in that world and start) does
not count: the next attempt flies instead, for every pilot alike.

A finished pilot x cell is reused on a rerun; the same one with other settings is refused. An
interrupted evaluation resumes from ``episodes.jsonl``. Records do not depend on the number of
workers or on Ray: every trial is flown alone, with one torch thread.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError
from causalnav.evaluation.cells import Cell, resolve_cells
from causalnav.evaluation.interventions import check_intervention, make_intervention
from causalnav.evaluation.pilots import (
    ANY_PROTOCOL,
    BASELINES,
    PROTOCOL_FREE,
    WEATHER_BLIND,
    check_protocol,
    is_run_spec,
)
from causalnav.parallel import check_workers, run_jobs

#: Sub-stream of the evaluation seeds.
EVAL_STREAM = 0xE7A1
#: Evaluation episode seeds start here (collection seeds are below 2**32).
EVAL_SEED_OFFSET = 2**32
#: Evaluation world seeds start here (collection worlds are below 2**31).
EVAL_WORLD_OFFSET = 2**31
#: Image side of pilots that do not look (the expert and the blind baselines), px.
BLIND_IMAGE_SIZE = 32
SETTINGS_FILE, RECORDS_FILE, TABLE_FILE = "settings.json", "episodes.jsonl", "episodes.csv"
RECORD_COLUMNS = ("pilot", "model", "run", "task", "world", "weather", "protocol", "seed", "trial",
                  "attempts", "episode_seed", "world_seed", "success", "reason", "steps",
                  "sim_time", "path_length", "min_clearance", "final_distance", "intervention",
                  "intervention_s", "retarget_s", "distractor_reached")


def trial_seeds(seed: int, trial: int, attempt: int) -> tuple[int, int]:
    """``(episode_seed, world_seed)`` of attempt ``attempt`` of trial ``trial``."""
    a, b = np.random.SeedSequence([int(seed), int(trial), int(attempt), EVAL_STREAM]).generate_state(2)
    return EVAL_SEED_OFFSET + int(a), EVAL_WORLD_OFFSET + (int(b) & 0x7FFFFFFF)


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate and where.

    Attributes:
        pilots: run folders (``runs/<task>-<world>/<model>/seed<k>``) or baseline names
            (``expert``, ``straight``, ``forward``).
        cells: cell names (``static-fog``) or sets (``paper``, ``table4``, ``detour``).
        world: ``forest`` or ``neighborhood`` (or a registered env id).
        protocol: ``paper`` (yaw faces the marker, the authors') or ``free``.
        trials: trials per pilot x cell (the paper: 50).
        seed: evaluation seed: the worlds and starts.
        workers: parallel processes; ``ray_address``: run on Ray instead (``local`` or an address).
        out: the evaluation folder.
        video: write the first this-many flights of each pilot x cell as videos (and flights).
        image_size: camera side in px; None: each run's own, and 32 px for pilots that do not look.
        time_limit_s: simulated seconds per trial (the authors' configs: 30).
        max_attempts: attempts per trial whose placement may fail before the cell is refused.
        intervention: None, ``move-target`` or ``distractor`` (see
            :mod:`causalnav.evaluation.interventions`), at ``intervention_s`` seconds.
        progress: show a progress bar.
    """

    pilots: tuple[str, ...]
    cells: tuple[str, ...] = ("static-clear",)
    world: str = "forest"
    protocol: str = "paper"
    trials: int = 10
    seed: int = 0
    workers: int = 1
    out: Path = Path("evals")
    video: int = 0
    image_size: int | None = None
    time_limit_s: float = 30.0
    max_attempts: int = 20
    intervention: str | None = None
    intervention_s: float = 2.0
    ray_address: str | None = None
    progress: bool = True
    env_id: str = field(init=False)

    def __post_init__(self) -> None:
        from causalnav.data.collect import _env_id

        object.__setattr__(self, "pilots", tuple(str(p) for p in self.pilots))
        object.__setattr__(self, "cells", tuple(self.cells))
        object.__setattr__(self, "out", Path(self.out))
        if not self.pilots:
            raise ConfigError(f"no pilot given: name a run folder or one of {', '.join(BASELINES)}")
        check_protocol(self.protocol)
        for name in ("trials", "seed", "video", "max_attempts"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{name}={value!r} must be an integer")
        if self.trials <= 0:
            raise ConfigError(f"trials={self.trials}; fly at least 1 trial per cell")
        if self.seed < 0 or self.video < 0 or self.max_attempts < 1:
            raise ConfigError(f"seed={self.seed}, video={self.video}, max_attempts={self.max_attempts}: "
                              "use seed >= 0, video >= 0, max_attempts >= 1")
        check_workers(self.workers)
        if not self.time_limit_s > 0:
            raise ConfigError(f"time_limit_s={self.time_limit_s!r}; give a positive number of seconds")
        if self.image_size is not None:
            from causalnav.models.conv_head import conv_output_shape

            conv_output_shape(self.image_size)
        object.__setattr__(self, "env_id", _env_id(self.world))
        from causalnav.sim.registry import check_workers_for

        check_workers_for(self.env_id, self.workers)
        for cell in resolve_cells(self.cells):  # unknown cells fail here
            check_intervention(self.intervention, cell.task)
        if not self.intervention_s >= 0:
            raise ConfigError(f"intervention_s={self.intervention_s!r}; give seconds >= 0")

    @property
    def world_kind(self) -> str:
        from causalnav.sim.registry import ENV_WORLDS

        return ENV_WORLDS.get(self.env_id, self.env_id)


@dataclass(frozen=True)
class PilotSpec:
    """A resolved pilot: ``key`` names its folder, ``spec`` builds it in a worker."""

    key: str
    spec: str
    image_size: int
    identity: dict[str, Any]


@dataclass(frozen=True)
class TrialJob:
    """One trial to fly in a worker (picklable)."""

    folder: str
    pilot: str
    protocol: str
    env_id: str
    task: str
    weather: str
    image_size: int
    seed: int
    trial: int
    max_attempts: int
    time_limit_s: float
    video: bool
    intervention: str | None = None
    intervention_s: float = 2.0


def resolve_pilot(spec: str, image_size: int | None, protocol: str) -> PilotSpec:
    """Check a pilot spec in the main process (a missing run fails here, warnings show once)."""
    if not is_run_spec(spec):
        return PilotSpec(spec, spec, image_size or BLIND_IMAGE_SIZE, {"pilot": spec})
    from causalnav.evaluation.pilots import PolicyPilot, load_policy_run

    run = load_policy_run(spec)
    PolicyPilot.from_run(run, protocol)  # warns when the protocol does not match the data
    size = int(run.policy.config.image_size)
    if image_size is not None and image_size != size:
        raise ConfigError(f"{spec} was built for {size}x{size} images, not {image_size}x{image_size}: "
                          f"evaluate it with --image-size {size}")
    digest = hashlib.sha256(Path(run.path).read_bytes()).hexdigest()[:16]
    flight = run.flight
    key = f"{run.meta['model']}-seed{run.meta['train_config']['seed']}-{flight.task}-{flight.world}"
    identity = {"pilot": key, "run": str(Path(run.path).parent.resolve()), "checkpoint": f"sha256:{digest}",
                "model": run.meta["model"], "trained_task": flight.task, "trained_world": flight.world,
                "speed": flight.speed, "yaw": flight.yaw}
    return PilotSpec(key, str(Path(run.path).parent.resolve()), size, identity)


def cell_settings(config: EvalConfig, pilot: PilotSpec, cell: Cell) -> dict[str, Any]:
    """What identifies the results of one pilot x cell (stored in ``settings.json``)."""
    name = cell.name + (f"+{config.intervention}" if config.intervention else "")
    return {**pilot.identity, "task": cell.task, "weather": cell.weather, "cell": name,
            "world": config.world_kind, "env_id": config.env_id, "protocol": config.protocol,
            "trials": config.trials, "seed": config.seed, "image_size": pilot.image_size,
            "time_limit_s": config.time_limit_s, "max_attempts": config.max_attempts,
            "intervention": config.intervention,
            "intervention_s": config.intervention_s if config.intervention else None}


def flown_as(spec: str, protocol: str, cell: Cell) -> tuple[str, Cell]:
    """The protocol and cell a pilot's records of ``cell`` are filed under: a pilot that does not
    read the image flies in clear weather (the weather only changes the frames), a protocol-free
    one under ``"any"``; the closed-loop table shows them in every cell they stand for."""
    if spec in WEATHER_BLIND:
        cell = Cell(cell.task, "Clear-v0")
    return (ANY_PROTOCOL if spec in PROTOCOL_FREE else protocol), cell


def cell_folder(out: Path, pilot: PilotSpec, protocol: str, world: str, cell: Cell,
                intervention: str | None = None) -> Path:
    return out / pilot.key / protocol / world / (cell.name + (f"+{intervention}" if intervention else ""))


#: Settings that say which asked cells a folder's records stand for (merged, not compared).
STANDS_FOR = ("stands_for", "protocols_for")


def _open_cell(folder: Path, settings: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """Create the folder or check it holds the same settings; return the finished trials."""
    path = folder / SETTINGS_FILE
    if path.is_file():
        stored = json.loads(path.read_text())
        merged = {k: sorted(set(stored.get(k, [])) | set(settings[k])) for k in STANDS_FOR}
        if any(merged[k] != stored.get(k) for k in STANDS_FOR):
            _write_atomic(path, json.dumps({**stored, **merged}, indent=1, sort_keys=True) + "\n")
        keys = sorted((set(stored) | set(settings)) - {"code_version", *STANDS_FOR})
        diffs = [f"{k}: stored {stored.get(k)!r}, asked {settings.get(k)!r}" for k in keys
                 if stored.get(k) != settings.get(k)]
        if diffs:
            raise ConfigError(f"{folder} holds this pilot and cell with other settings ({'; '.join(diffs)}); "
                              "rerun with the same settings to resume or reuse it, or use another --out")
    else:
        from causalnav import code_version

        folder.mkdir(parents=True, exist_ok=True)
        _write_atomic(path, json.dumps({**settings, "code_version": code_version()}, indent=1,
                                       sort_keys=True) + "\n")
    records = read_records(folder)
    stored = folder / RECORDS_FILE
    if stored.is_file() and len(stored.read_text().splitlines()) != len(records):
        # a killed writer left a torn line: keep the whole records only, so appends stay parseable
        _write_atomic(stored, "".join(json.dumps(records[k], sort_keys=True) + "\n" for k in sorted(records)))
    return records


def read_records(folder: Path) -> dict[int, dict[str, Any]]:
    """Trial -> record of the finished trials of one cell folder (a torn last line is ignored:
    that trial is flown again)."""
    records: dict[int, dict[str, Any]] = {}
    path = folder / RECORDS_FILE
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            records[int(rec["trial"])] = rec
    return records


def _write_atomic(path: Path, text: str) -> None:
    from causalnav.files import write_atomic

    write_atomic(path, text)


def _append(path: Path, record: dict[str, Any]) -> None:
    with path.open("a") as f:
        f.write(json.dumps(record, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_table(folder: Path, records: dict[int, dict[str, Any]]) -> Path:
    """``episodes.csv``: every record, sorted by trial."""
    path = folder / TABLE_FILE
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RECORD_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for trial in sorted(records):
            writer.writerow({k: "" if records[trial].get(k) is None else records[trial][k]
                             for k in RECORD_COLUMNS})
    os.replace(tmp, path)
    return path


# ------------------------------------------------------------------------------------ workers
@lru_cache(maxsize=4)
def _pilot(spec: str, protocol: str) -> Any:
    from causalnav.evaluation.pilots import make_pilot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # shown once in the main process by resolve_pilot
        return make_pilot(spec, protocol)


_ENVS: dict[tuple[Any, ...], Any] = {}


def _env(job: TrialJob) -> Any:
    """One env per process and cell (kept: building the renderer costs more than a reset)."""
    from causalnav.data.record import make_flight_env

    key = (job.env_id, job.task, job.weather, job.image_size, job.time_limit_s)
    if key not in _ENVS:
        for old in _ENVS.values():
            old.close()
        _ENVS.clear()
        from causalnav.sim.registry import CONTROL_RATE_HZ

        _ENVS[key] = make_flight_env(job.env_id, job.task, weather=job.weather,
                                     image_size=job.image_size,
                                     max_episode_steps=round(job.time_limit_s * CONTROL_RATE_HZ))
    return _ENVS[key]


def fly_trial(job: TrialJob) -> dict[str, Any]:
    """Fly one trial (its attempts until one is placed); return its record (and its flight's
    files written under the cell folder when ``job.video``)."""
    import torch

    from causalnav.data.record import EpisodeRecorder
    from causalnav.tasks import rollout

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the same numbers whatever the number of workers
    try:
        env = _env(job)
        pilot = _pilot(job.pilot, job.protocol)
        for attempt in range(job.max_attempts):
            episode_seed, world_seed = trial_seeds(job.seed, job.trial, attempt)
            recorder = EpisodeRecorder() if job.video else None
            change = (make_intervention(job.intervention, episode_seed, at_s=job.intervention_s)
                      if job.intervention else None)
            observers = [o for o in (change, recorder) if o is not None]
            # a backend without procedural worlds (AirSim) has one map: the seed places the start
            procedural = getattr(env.unwrapped, "procedural_world", True)
            outcome = rollout(env, pilot, seed=episode_seed,
                              options={"world_seed": world_seed} if procedural else None,
                              observers=observers)
            world_seed = world_seed if procedural else None
            if outcome.steps == 0 and env.unwrapped.task.failure is not None:
                continue  # no valid scenario here: the next attempt, for every pilot alike
            record = {"folder": job.folder, "trial": job.trial, "attempts": attempt + 1, "episode_seed": episode_seed,
                      "world_seed": world_seed, "success": outcome.success, "reason": outcome.reason,
                      "steps": outcome.steps, "sim_time": outcome.sim_time,
                      "path_length": outcome.path_length, "min_clearance": outcome.min_clearance,
                      "final_distance": outcome.final_distance}
            if change is not None:
                record.update(change.summary())
            if recorder is not None and outcome.steps > 0:
                record["flight"] = _save_flight(job, env.unwrapped, recorder, outcome, episode_seed)
            return record
        return {"folder": job.folder, "trial": job.trial, "attempts": job.max_attempts, "episode_seed": None,
                "world_seed": None, "success": False, "reason": "no-placement", "steps": 0,
                "sim_time": 0.0, "path_length": 0.0, "min_clearance": None, "final_distance": None}
    finally:
        torch.set_num_threads(threads)


def _save_flight(job: TrialJob, env: Any, recorder: Any, outcome: Any, seed: int) -> dict[str, Any]:
    """Write the flight as an annotated video and as an episode group of ``flights/``."""
    from causalnav.data.export import render_frames, write_video
    from causalnav.data.record import episode_attrs
    from causalnav.data.schema import Episode
    from causalnav.data.store import write_episode_group

    folder = Path(job.folder)
    arrays = recorder.arrays()
    attrs = episode_attrs(env, job.env_id, weather=job.weather, weather_intensity=1.0, seed=seed,
                          image_size=job.image_size, pilot_config={"pilot": job.pilot,
                                                                    "protocol": job.protocol},
                          reason=outcome.reason, stats=dict(outcome.stats, steps=outcome.steps))
    episode = Episode(arrays, attrs).validate()
    frames = render_frames(arrays, attrs["camera"], 0, 40, True, float(attrs["control_rate_hz"]))
    video = write_video(frames, folder / "videos" / f"trial{job.trial:03d}.mp4", float(attrs["control_rate_hz"]))
    entry = write_episode_group(folder / "flights", job.trial, episode, seed=seed, attempt=0,
                                split="train")
    return {"video": str(video.relative_to(folder)), "entry": entry.to_dict(),
            "image_size": list(episode.image_size)}


# ------------------------------------------------------------------------------------ driver
def evaluate(config: EvalConfig, on_record: Callable[[dict[str, Any]], None] | None = None) -> Path:
    """Fly every pilot x cell of ``config`` (reusing and resuming what ``config.out`` holds);
    return the evaluation folder. ``on_record`` sees each trial's record as it lands."""
    from causalnav.data.manifest import EpisodeEntry
    from causalnav.evaluation.progress import EvalProgress

    cells = resolve_cells(config.cells)
    pilots = [resolve_pilot(p, config.image_size, config.protocol) for p in config.pilots]
    if len({p.key for p in pilots}) != len(pilots):
        raise ConfigError(f"the same pilot is given twice: {[p.key for p in pilots]}")
    jobs: list[TrialJob] = []
    folders: dict[str, tuple[dict[int, dict[str, Any]], dict[str, Any]]] = {}
    flights: dict[str, Any] = {}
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
                _open_cell(folder, stored)
                continue
            assert name == settings["cell"]
            done = _open_cell(folder, settings)
            folders[str(folder)] = (done, settings)
            if config.video:
                flights[str(folder)] = _flights_writer(folder, min(config.video, config.trials),
                                                       pilot.image_size)
            jobs += [TrialJob(str(folder), pilot.spec, config.protocol, config.env_id, cell.task,
                              cell.weather, pilot.image_size, config.seed, k, config.max_attempts,
                              config.time_limit_s, k < config.video, config.intervention,
                              config.intervention_s)
                     for k in range(config.trials) if k not in done]
    with EvalProgress(total=config.trials * len(folders), done=sum(len(d) for d, _ in folders.values()),
                      enabled=config.progress) as progress:
        for folder, (done, _) in folders.items():
            if len(done) >= config.trials:
                write_table(Path(folder), done)
        for result in run_jobs(fly_trial, _ordered(jobs), config.workers, config.ray_address):
            job_folder = Path(result.pop("folder"))
            done, settings = folders[str(job_folder)]
            record = _full_record(settings, result)
            if "flight" in result:
                flight = result.pop("flight")
                writer = flights[str(job_folder)]
                entry = EpisodeEntry.from_dict(flight["entry"])
                if entry.slot not in writer.finished_slots:
                    writer.record(entry, tuple(flight["image_size"]))
            _append(job_folder / RECORDS_FILE, record)
            done[record["trial"]] = record
            progress.update(record)
            if on_record is not None:
                on_record(record)
            if record["reason"] == "no-placement":
                raise ConfigError(
                    f"{job_folder}: trial {record['trial']} found no valid {settings['task']!r} scenario in "
                    f"{config.max_attempts} attempts; try another --seed or --world, or raise --max-attempts")
            if len(done) >= config.trials:
                write_table(job_folder, done)
    return config.out


def _ordered(jobs: list[TrialJob]) -> list[TrialJob]:
    """Trials of every cell interleaved (trial 0 of each cell first): partial results of an
    interrupted run cover every cell."""
    return sorted(jobs, key=lambda j: (j.trial, j.folder))


def _full_record(settings: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    record = {"pilot": settings["pilot"], "model": settings.get("model", settings["pilot"]),
              "run": settings.get("run", ""), "task": settings["task"], "world": settings["world"],
              "weather": settings["weather"], "protocol": settings["protocol"], "seed": settings["seed"]}
    record.update({k: v for k, v in result.items() if k != "flight"})
    return record


def _flights_writer(folder: Path, count: int, image_size: int) -> Any:
    from causalnav.data.store import DatasetWriter

    return DatasetWriter(folder / "flights", {"flights": str(folder.name), "image_size": image_size},
                         requested_episodes=count, val_fraction=0.0, split_seed=0)
