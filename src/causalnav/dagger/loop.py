"""The DAgger loop: fly the learner under the expert's shadow, relabel, retrain, evaluate.

``dagger(config)`` fills ``config.out``::

    OUT/dagger.json          the settings (a resumed run must match them)
    OUT/baselines/           evaluate: expert, straight, forward on the evaluation cells
    OUT/round-0/eval/        evaluate: the learner it started from (behaviour cloning)
    OUT/round-<k>/data/      round k's flights: a dataset (format 2) with the expert's labels
                             (and, with --label avoid, data/relabel/avoid/: their avoid labels)
    OUT/round-<k>/runs/      the learner retrained on the expert data + rounds 1..k
    OUT/round-<k>/eval/      evaluate: that learner, on the held-out evaluation seeds
    OUT/dagger.md|csv|png    success per round with 95% Wilson intervals, beside the baselines

Round k flies ``episodes`` slots with the previous round's learner and the expert shadowing it
(:class:`~causalnav.expert.shadow.ShadowedFlight`, the rule of :mod:`causalnav.dagger.config`);
every flown step is kept with its label, a crash too (up to the crash), and states the expert
could not label are left out of the loss. Retraining is warm-started from the previous round's
best weights (``epochs`` more epochs, the learning rate of the run it started from): a fresh
start each round would cost the full training again for every round, on two cores the whole
budget, and the aggregate data set already holds every earlier round's states. It trains on the
expert dataset's training split plus every round's flights with the expert's labels
(``--label expert``; ``target``: the straight line to the target from every state, which a run
trained on it continues with; ``avoid``: the direction around what each state's frame shows, see
below), validated and tested on the expert dataset's held-out episodes.

With ``--label avoid`` the expert dataset must have been relabelled (``causalnav data relabel
DATA --label avoid``; :func:`make_plan` names the command otherwise), and each round's flights
are relabelled the same way once flown (:func:`causalnav.data.relabel.relabel`, with the
expert dataset's stored settings, into ``round-<k>/data/relabel/avoid/``): every learner state's
depth is re-rendered from its stored simulator state, so the labels are exactly what ``data
relabel`` gives, and the relabelling resumes episode by episode like the flights. It is counted
in the round's ``fly_s``.

Everything resumes: a slot's episode is written atomically and skipped when rerun, training
resumes from its last checkpoint, evaluation from its records; the slots' contents depend only
on the settings, never on the number of workers or Ray.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from causalnav.dagger.config import DAGGER_LABELS, RULE, DaggerConfig, dagger_seed
from causalnav.errors import ConfigError, DataError
from causalnav.files import write_atomic
from causalnav.parallel import run_jobs

if TYPE_CHECKING:
    from causalnav.data.manifest import EpisodeEntry
    from causalnav.tasks.rollout import Pilot

SETTINGS_FILE = "dagger.json"
BASELINE_PILOTS = ("expert", "straight", "forward")


@dataclass(frozen=True)
class Plan:
    """A :class:`DaggerConfig` resolved against the run it starts from."""

    config: DaggerConfig
    model: str
    train: dict[str, Any]
    task: str
    world: str
    env_id: str
    image_size: int
    data: str
    expert: dict[str, Any]
    cells: tuple[str, ...]
    #: the expert dataset's task options (target size, start offset): the rounds fly them too
    task_options: dict[str, Any]
    #: what the rounds retrain on (``DaggerConfig.label`` resolved against the run)
    label: str = "expert"
    #: with label ``avoid``: the AvoidConfig fields the expert dataset was relabelled with (the
    #: rounds' flights are relabelled with them)
    avoid: dict[str, Any] | None = None

    def identity(self) -> dict[str, Any]:
        # the label and the task options are stored only when they differ from the defaults, so
        # folders written before either existed still resume
        return {**self.config.identity(), "model": self.model, "task": self.task, "world": self.world,
                "env_id": self.env_id, "image_size": self.image_size, "data": self.data,
                "expert": self.expert, "eval_cells": list(self.cells),
                **({"task_options": self.task_options} if self.task_options else {}),
                **({"label": self.label} if self.label != "expert" else {})}

    def round_dir(self, k: int) -> Path:
        return self.config.out / f"round-{k}"


def make_plan(config: DaggerConfig) -> Plan:
    """Resolve ``config`` against its run; ``ConfigError`` when they disagree (saying both)."""
    from causalnav.data.reader import open_dataset
    from causalnav.pilots import load_policy_run
    from causalnav.sim.registry import ENV_WORLDS, env_id_for

    if not Path(config.run).exists():
        raise DataError(f"--run {config.run} does not exist: give a run folder written by causalnav train "
                        "(runs/<task>-<world>/<model>/seed<k>)")
    run = load_policy_run(config.run)
    flight = run.flight
    if config.task is not None and config.task != flight.task:
        raise ConfigError(f"{config.run} was trained on the {flight.task!r} task, and DAgger was asked "
                          f"to fly {config.task!r}: give --task {flight.task}, or a run of that task")
    if config.image_size is not None and config.image_size != flight.image_size:
        raise ConfigError(f"{config.run} takes {flight.image_size} px images, and DAgger was asked for "
                          f"--image-size {config.image_size}: give --image-size {flight.image_size}, "
                          "or a run trained at that size")
    env_id = env_id_for(config.world or flight.world)
    data = config.data or str(run.meta.get("dataset", {}).get("path", ""))
    if not data:
        raise DataError(f"{config.run} names no dataset: give --data (the expert dataset it learned from)")
    dataset = open_dataset(data)
    expert = dict(dataset.config.get("expert") or {})
    task = flight.task
    cells = config.eval_cells or (f"{task}-clear",)
    train = dict(run.meta["train_config"])
    run_label = str(train.get("label", "displacement"))
    label = config.label or (run_label if run_label in DAGGER_LABELS else "expert")
    avoid = _avoid_settings(dataset) if label == "avoid" else None
    return Plan(config=config, model=str(run.meta["model"]), train=train,
                task=task, world=ENV_WORLDS.get(env_id, env_id), env_id=env_id,
                image_size=int(flight.image_size), data=str(Path(data).resolve()), expert=expert,
                cells=tuple(cells), task_options=dict(dataset.config.get("task_options") or {}),
                label=label, avoid=avoid)


def _avoid_settings(dataset: Any) -> dict[str, Any]:
    """The avoid label's settings the expert ``dataset`` was relabelled with; ``DataError`` with
    the command that relabels it when an episode of it holds no avoid labels (of its recording)."""
    from causalnav.data.relabel import CONFIG_FILE, is_relabelled, relabel_command, relabel_dir

    missing = [e.name for e in dataset.entries if not is_relabelled(dataset, e.slot, "avoid")]
    config = relabel_dir(dataset.root, "avoid") / CONFIG_FILE
    if missing or not config.is_file():
        missing = missing or [e.name for e in dataset.entries]  # no settings: none counts as labelled
        raise DataError(f"--label avoid: {len(missing)} of the {len(dataset.entries)} episodes of the expert "
                        f"dataset {dataset.root} hold no avoid labels (e.g. {missing[0]}); compute "
                        f"them from the stored states with `{relabel_command(dataset.root, 'avoid')}`, "
                        "then run DAgger again")
    return dict(json.loads(config.read_text())["config"])


def _open_settings(plan: Plan) -> None:
    """Write ``dagger.json``, or check the folder's matches (``ConfigError`` naming the differences)."""
    out = plan.config.out
    path = out / SETTINGS_FILE
    wanted = json.loads(json.dumps(plan.identity()))
    if path.is_file():
        stored = json.loads(path.read_text())
        diffs = [f"{k}: stored {stored.get(k)!r}, asked {wanted.get(k)!r}"
                 for k in sorted(set(stored) | set(wanted)) if stored.get(k) != wanted.get(k)]
        if diffs:
            raise ConfigError(f"{out} holds another DAgger run ({'; '.join(diffs)}); continue it with "
                              "its own settings (the same command; --rounds may grow), or choose a new --out")
        return
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} is not empty and holds no DAgger run ({SETTINGS_FILE}); choose a new --out")
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(wanted, indent=1, sort_keys=True) + "\n")


# ------------------------------------------------------------------ the flights of a round
@dataclass(frozen=True)
class FlightJob:
    """One slot of a round, sent to a worker (picklable)."""

    root: str
    round: int
    slot: int
    seed: int
    run: str
    protocol: str
    env_id: str
    task: str
    image_size: int
    expert: dict[str, Any]
    beta: float
    hold_s: float
    max_steps: int
    max_attempts: int
    split: str
    task_options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RoundSlotResult:
    """What a worker reports for one slot: the entry written (None: no attempt was placed), the
    reasons of all attempts, the image size and who flew how many steps."""

    slot: int
    entry: EpisodeEntry | None
    reasons: tuple[str, ...]
    image_size: tuple[int, int] | None
    counts: dict[str, int]


@lru_cache(maxsize=2)
def _learner(run: str, protocol: str) -> Pilot:
    import warnings

    from causalnav.pilots import make_pilot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mismatch warnings were shown by the main process
        return make_pilot(run, protocol)


def fly_round_slot(job: FlightJob) -> RoundSlotResult:
    """Fly attempts of one slot until one is placed; write its episode; return the result."""
    import torch

    from causalnav.data.record import record_flight
    from causalnav.data.store import write_episode_group
    from causalnav.expert import ShadowedFlight
    from causalnav.sim.registry import cached_env
    from causalnav.tasks.engine import fly_attempts

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the same numbers whatever the number of workers
    try:
        env = cached_env(job.env_id, task=job.task, image_size=job.image_size, max_steps=job.max_steps,
                         task_options=job.task_options)
        learner = _learner(job.run, job.protocol)
        pilots: list[ShadowedFlight] = []

        def attempt(a: int) -> Any:
            seed = dagger_seed(job.seed, job.round, job.slot, a)
            pilot = ShadowedFlight(job.expert, learner, beta=job.beta, hold_s=job.hold_s, seed=seed)
            pilots.append(pilot)
            return record_flight(env, job.env_id, seed, pilot, image_size=job.image_size, keep="any")

        flown = fly_attempts(attempt, keep=lambda r: r.episode is not None, max_attempts=job.max_attempts)
    finally:
        torch.set_num_threads(threads)
    reasons = tuple(str(r.reason) for r in flown.tried)
    if flown.kept is None or flown.kept.episode is None or flown.attempt is None:
        return RoundSlotResult(job.slot, None, reasons, None, {})
    episode = flown.kept.episode
    entry = write_episode_group(Path(job.root), job.slot, episode,
                                seed=dagger_seed(job.seed, job.round, job.slot, flown.attempt),
                                attempt=flown.attempt, split=job.split, failures=reasons[:-1])
    return RoundSlotResult(job.slot, entry, reasons, episode.image_size, dict(pilots[-1].counts))


def fly_round(plan: Plan, k: int, learner: str) -> Path:
    """Fly (or finish) round ``k``'s slots with ``learner``; return its dataset folder (with
    label ``avoid``: relabelled with it, see the module docstring)."""
    from causalnav.data.progress import CollectProgress
    from causalnav.data.store import DatasetWriter
    from causalnav.sim.contract import CONTROL_RATE_HZ

    c = plan.config
    root = plan.round_dir(k) / "data"
    identity = {"dagger_round": k, "learner": str(Path(learner).resolve()), "task": plan.task,
                "world": plan.world, "env_id": plan.env_id, "image_size": plan.image_size,
                "seed": c.seed, "episodes": c.episodes, "expert": plan.expert, "protocol": c.protocol,
                "beta": c.beta_of(k), "hold_s": c.hold_s, "time_limit_s": c.time_limit_s,
                "rule": RULE,
                **({"task_options": plan.task_options} if plan.task_options else {})}
    writer = DatasetWriter(root, identity, requested_episodes=c.episodes, val_fraction=0.2,
                           split_seed=c.seed, test_fraction=0.0)
    todo = [j for j in range(c.episodes) if j not in writer.finished_slots]
    jobs = [FlightJob(root=str(root), round=k, slot=j, seed=c.seed, run=str(learner), protocol=c.protocol,
                      env_id=plan.env_id, task=plan.task, image_size=plan.image_size, expert=plan.expert,
                      beta=c.beta_of(k), hold_s=c.hold_s, max_steps=round(c.time_limit_s * CONTROL_RATE_HZ),
                      max_attempts=c.max_attempts, split=writer.split_of(j), task_options=plan.task_options)
            for j in todo]
    with CollectProgress(total=c.episodes, done=c.episodes - len(todo), enabled=c.progress) as progress:
        for result in run_jobs(fly_round_slot, jobs, c.workers, c.ray_address):
            progress.update(result)  # type: ignore[arg-type]
            if result.entry is None:
                counts = ", ".join(f"{r} x{n}" for r, n in Counter(result.reasons).most_common())
                raise ConfigError(f"round {k} slot {result.slot}: no placed scenario in {c.max_attempts} "
                                  f"attempts ({counts}); try another --seed or raise --max-attempts")
            assert result.image_size is not None
            writer.record(result.entry, result.image_size)
    if plan.label == "avoid":  # the learner's own states, labelled by what their frames show
        from causalnav.data.relabel import relabel
        from causalnav.expert.avoid import AvoidConfig

        relabel(root, "avoid", AvoidConfig.from_dict(plan.avoid or {}))
    return root


# ------------------------------------------------------------------ training and evaluation
def train_round(plan: Plan, k: int, learner: str, datasets: list[Path]) -> Path:
    """Retrain on the expert data + ``datasets``, warm-started from ``learner``; return the run."""
    from causalnav.training import TrainConfig, train

    c = plan.config
    base = {key: value for key, value in plan.train.items() if key in TrainConfig.__dataclass_fields__}
    config = TrainConfig.from_dict(base).replace(
        data=plan.data, extra_data=tuple(str(d) for d in datasets), label=plan.label,
        init_from=str(learner), epochs=c.epochs, out=str(plan.round_dir(k) / "runs"),
        progress_bar=c.progress)
    return train(config)


def evaluate_round(plan: Plan, out: Path, pilots: tuple[str, ...]) -> Path:
    """``evaluate`` the pilots on the evaluation cells into ``out`` (resumes)."""
    from causalnav.evaluation import EvalConfig, evaluate

    c = plan.config
    return evaluate(EvalConfig(pilots=pilots, cells=plan.cells, world=plan.env_id, protocol=c.protocol,
                               trials=c.eval_trials, seed=c.eval_seed, workers=c.workers,
                               out=out, time_limit_s=c.time_limit_s, ray_address=c.ray_address,
                               progress=c.progress, target_size=plan.task_options.get("target_size")))


def dagger(config: DaggerConfig) -> Path:
    """Run (or resume) every round of ``config``; return the output folder (see the module
    docstring)."""
    from causalnav.dagger.table import write_dagger_table

    plan = make_plan(config)
    _open_settings(plan)
    out = config.out
    evaluate_round(plan, out / "baselines", BASELINE_PILOTS)
    evaluate_round(plan, plan.round_dir(0) / "eval", (config.run,))
    learner = config.run
    datasets: list[Path] = []
    for k in range(1, config.rounds + 1):
        start = time.perf_counter()
        datasets.append(fly_round(plan, k, learner))
        flown = time.perf_counter() - start
        run = train_round(plan, k, learner, datasets)
        trained = time.perf_counter() - start - flown
        evaluate_round(plan, plan.round_dir(k) / "eval", (str(run),))
        _write_round_summary(plan, k, run, {"fly_s": flown, "train_s": trained,
                                            "eval_s": time.perf_counter() - start - flown - trained})
        learner = str(run)
    write_dagger_table(out)
    return out


def _write_round_summary(plan: Plan, k: int, run: Path, seconds: dict[str, float]) -> None:
    """``round-<k>/summary.json``: the round's beta, run, flights and records (labelled, who
    flew), and how long its stages took (this process, last time they ran)."""
    from causalnav.data.info import expert_label_counts
    from causalnav.data.reader import open_dataset

    dataset = open_dataset(plan.round_dir(k) / "data")
    counts = expert_label_counts(dataset) or {"labelled": 0, "flown_by": {}}
    reasons = Counter(str(dataset.attrs(e.slot).get("reason")) for e in dataset.entries)
    summary = {"round": k, "beta": plan.config.beta_of(k), "run": str(run), "episodes": len(dataset.entries),
               "records": sum(e.length for e in dataset.entries), "labelled": counts["labelled"],
               "flown_by": counts["flown_by"], "reasons": dict(reasons), "seconds": seconds}
    write_atomic(plan.round_dir(k) / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
