"""The evaluation folder: one sub-folder per pilot x protocol x world x cell, and its records::

    OUT/<pilot>/<protocol>/<world>/<cell>/
        settings.json     what identifies the results (pilot and its checkpoint, cell, seeds, ...)
        episodes.jsonl    one record per finished trial, appended as trials finish (resume)
        episodes.csv      all records sorted by trial, once the cell is complete
        videos/           the first ``video`` flights, annotated (mp4)
        flights/          the same flights as a dataset folder (``causalnav explain`` reads it)

A finished pilot x cell is reused on a rerun; the same one with other settings is refused
(:func:`open_cell`). An interrupted evaluation resumes from ``episodes.jsonl``.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError
from causalnav.evaluation.cells import EvalCell
from causalnav.evaluation.config import EvalConfig, PilotSpec
from causalnav.files import write_atomic
from causalnav.pilots import ANY_PROTOCOL, PROTOCOL_FREE, WEATHER_BLIND

SETTINGS_FILE, RECORDS_FILE, TABLE_FILE = "settings.json", "episodes.jsonl", "episodes.csv"
RECORD_COLUMNS = ("pilot", "model", "run", "task", "world", "weather", "protocol", "seed", "trial",
                  "attempts", "episode_seed", "world_seed", "success", "reason", "steps",
                  "sim_time", "path_length", "min_clearance", "final_distance", "intervention",
                  "intervention_s", "retarget_s", "distractor_reached")


def cell_settings(config: EvalConfig, pilot: PilotSpec, cell: EvalCell) -> dict[str, Any]:
    """What identifies the results of one pilot x cell (stored in ``settings.json``)."""
    name = cell.name + (f"+{config.intervention}" if config.intervention else "")
    return {**pilot.identity, "task": cell.task, "weather": cell.weather, "cell": name,
            "world": config.world_kind, "env_id": config.env_id, "protocol": config.protocol,
            "trials": config.trials, "seed": config.seed, "image_size": pilot.image_size,
            "time_limit_s": config.time_limit_s, "max_attempts": config.max_attempts,
            "intervention": config.intervention,
            "intervention_s": config.intervention_s if config.intervention else None,
            # only when set, so that folders flown before the option resume
            # as JSON holds them (a range's tuple as a list), so that a rerun compares equal
            **({"task_options": json.loads(json.dumps(config.task_options(cell.task)))}
               if config.task_options(cell.task) else {})}


def flown_as(spec: str, protocol: str, cell: EvalCell) -> tuple[str, EvalCell]:
    """The protocol and cell a pilot's records of ``cell`` are filed under: a pilot that does not
    read the image flies in clear weather (the weather only changes the frames), a protocol-free
    one under ``"any"``; the closed-loop table shows them in every cell they stand for."""
    if spec in WEATHER_BLIND:
        cell = EvalCell(cell.task, "Clear-v0")
    return (ANY_PROTOCOL if spec in PROTOCOL_FREE else protocol), cell


def cell_folder(out: Path, pilot: PilotSpec, protocol: str, world: str, cell: EvalCell,
                intervention: str | None = None) -> Path:
    return out / pilot.key / protocol / world / (cell.name + (f"+{intervention}" if intervention else ""))


#: Settings that say which asked cells a folder's records stand for (merged, not compared).
STANDS_FOR = ("stands_for", "protocols_for")


def open_cell(folder: Path, settings: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """Create the folder or check it holds the same settings; return the finished trials."""
    path = folder / SETTINGS_FILE
    if path.is_file():
        stored = json.loads(path.read_text())
        merged = {k: sorted(set(stored.get(k, [])) | set(settings[k])) for k in STANDS_FOR}
        if any(merged[k] != stored.get(k) for k in STANDS_FOR):
            write_atomic(path, json.dumps({**stored, **merged}, indent=1, sort_keys=True) + "\n")
        keys = sorted((set(stored) | set(settings)) - {"code_version", *STANDS_FOR})
        diffs = [f"{k}: stored {stored.get(k)!r}, asked {settings.get(k)!r}" for k in keys
                 if stored.get(k) != settings.get(k)]
        if diffs:
            raise ConfigError(f"{folder} holds this pilot and cell with other settings ({'; '.join(diffs)}); "
                              "rerun with the same settings to resume or reuse it, or use another --out")
    else:
        from causalnav import code_version

        folder.mkdir(parents=True, exist_ok=True)
        write_atomic(path, json.dumps({**settings, "code_version": code_version()}, indent=1,
                                       sort_keys=True) + "\n")
    records = read_records(folder)
    stored = folder / RECORDS_FILE
    if stored.is_file() and len(stored.read_text().splitlines()) != len(records):
        # a killed writer left a torn line: keep the whole records only, so appends stay parseable
        write_atomic(stored, "".join(json.dumps(records[k], sort_keys=True) + "\n" for k in sorted(records)))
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


def append_record(path: Path, record: dict[str, Any]) -> None:
    with path.open("a") as f:
        f.write(json.dumps(record, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())


def write_table(folder: Path, records: dict[int, dict[str, Any]]) -> Path:
    """``episodes.csv``: every record, sorted by trial."""
    out = io.StringIO(newline="")
    writer = csv.DictWriter(out, fieldnames=RECORD_COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for trial in sorted(records):
        writer.writerow({k: "" if records[trial].get(k) is None else records[trial][k]
                         for k in RECORD_COLUMNS})
    return write_atomic(folder / TABLE_FILE, out.getvalue())




def full_record(settings: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """A worker's trial result with the cell's identity (pilot, model, run, task, ...) in front."""
    record = {"pilot": settings["pilot"], "model": settings.get("model", settings["pilot"]),
              "run": settings.get("run", ""), "task": settings["task"], "world": settings["world"],
              "weather": settings["weather"], "protocol": settings["protocol"], "seed": settings["seed"]}
    record.update({k: v for k, v in result.items() if k != "flight"})
    return record


def flights_writer(folder: Path, count: int, image_size: int) -> Any:
    """The ``flights/`` dataset writer of a cell folder (``count`` flights)."""
    from causalnav.data.store import DatasetWriter

    return DatasetWriter(folder / "flights", {"flights": str(folder.name), "image_size": image_size},
                         requested_episodes=count, val_fraction=0.0, split_seed=0)
