"""Collecting expert episodes into a dataset folder: :class:`CollectConfig` -> :func:`collect`.

Slot ``k`` (0..episodes-1), attempt ``j`` flies the expert with the episode seed
``episode_seed(seed, k, j)`` (= ``SeedSequence([seed, k, j])`` -> uint32); the first kept attempt
fills the slot. A slot's content therefore depends only on the config, never on the number of
workers, their scheduling or on interruptions: rerunning the same command skips the finished
slots and ends with the episodes, bit for bit, that one uninterrupted run makes.

Workers (:func:`causalnav.parallel.run_jobs`: processes, or Ray tasks when ``ray_address`` is
given) fly a slot and write its episode group themselves (atomically); the main process is the
only one writing the manifest.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.data.manifest import (
    FLIGHT_FN_KEY,
    LEGACY_FLIGHT_FN_KEY,
    EpisodeEntry,
    episode_seed,
    manifest_path,
    read_manifest,
    validate_split_settings,
)
from causalnav.data.store import DatasetWriter, write_episode_group
from causalnav.errors import ConfigError, DataError
from causalnav.parallel import check_workers, run_jobs
from causalnav.sim.contract import TARGET_SIZE_M

#: The expert, recorded through the rollout loop (:func:`causalnav.data.record.fly_expert_episode`),
#: unless ``CollectConfig.flight_fn`` names another ``module:function`` with that signature.
DEFAULT_FLIGHT_FN = "expert"
#: What datasets written before the tasks stage store for the same expert (read as "expert").
LEGACY_DEFAULT_FLIGHT_FN = "causalnav.expert.pilot:fly_expert_episode"


def _resolve_weather(name: str) -> str:
    from causalnav.weather import resolve_weather_name

    return resolve_weather_name(name)


def _flight_fn(path: str) -> Callable[..., Any]:
    if path == DEFAULT_FLIGHT_FN:
        from causalnav.data.record import fly_expert_episode

        return fly_expert_episode
    module, _, name = path.partition(":")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"flight_fn {path!r} cannot be imported ({err}); give 'module:function'") from err
    if not callable(fn):
        raise ConfigError(f"flight_fn {path!r} is not a function")
    return fn  # type: ignore[no-any-return]


def _default_expert() -> Any:
    from causalnav.expert import ExpertConfig

    return ExpertConfig()


def _as_dict(obj: Any) -> dict[str, Any]:
    if obj is None:
        return {}
    if hasattr(obj, "to_dict"):
        return dict(obj.to_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, dict):
        return dict(obj)
    raise ConfigError(f"expert={obj!r} is not an ExpertConfig (a dataclass) or a dict")


@dataclass(frozen=True)
class CollectConfig:
    """What to collect and where.

    ``task``: registered task name (``static``, ``occlusion``, ``chase``, ``hiking``);
    ``world``: ``forest`` or ``neighborhood`` (or a full env id); ``episodes``: slots to fill;
    ``seed``: dataset seed (episode seeds derive from it); ``image_size``: square image side, px;
    ``weather``: weather id or alias (``clear``, ``fog``, ...); ``out``: dataset folder;
    ``workers``: parallel processes; ``max_attempts``: attempts per slot before giving up;
    ``val_fraction``: share of episodes in the validation split (chooses the epoch);
    ``test_fraction``: share held out for the test split (never trained on nor used to choose
    the epoch; at least 1 episode of 3 or more); ``expert``: ``ExpertConfig`` or
    its dict (``None``: its defaults); ``ray_address``: run on a Ray cluster instead of local processes
    (all nodes must see ``out``); ``progress``: show a progress bar; ``flight_fn``: the function
    that flies and records one episode (``fly_expert_episode``'s signature), as
    ``module:function``, or ``"expert"`` for the expert (was ``pilot`` before the rename);
    ``noise``: standard deviation (m/s) of the noise injected into each horizontal component of
    the expert's executed command (DART; 0: none), the label staying its clean command;
    ``noise_hold``: seconds each noise draw is held (time-correlated); ``start_yaw_offset``:
    the target starts at least this many degrees off the camera axis (still in view; tasks
    with a static target: ``static``, ``static-detour``, ``occlusion``); ``target_size``: the
    edge of the red cube, m (the paper's voxel: 1.0; every task with the option: those, chase's
    moving cube and hiking's blazes).
    """

    task: str = "static"
    world: str = "forest"
    episodes: int = 10
    seed: int = 0
    image_size: int = 128
    weather: str = "Clear-v0"
    out: Path = Path("data/static-forest")
    workers: int = 1
    max_attempts: int = 20
    val_fraction: float = 0.2
    test_fraction: float = 0.2
    expert: Any = None
    ray_address: str | None = None
    progress: bool = True
    flight_fn: str = DEFAULT_FLIGHT_FN
    noise: float = 0.0
    noise_hold: float = 0.5
    start_yaw_offset: float = 0.0
    target_size: float = TARGET_SIZE_M
    env_id: str = field(init=False)

    def __post_init__(self) -> None:
        for name in ("episodes", "workers", "max_attempts", "image_size", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{name}={value!r} must be an integer")
        if self.episodes < 1:
            raise ConfigError(f"episodes={self.episodes}; ask for at least 1 episode")
        check_workers(self.workers)
        if self.max_attempts < 1:
            raise ConfigError(f"max_attempts={self.max_attempts}; use at least 1 attempt per slot")
        if self.seed < 0:
            raise ConfigError(f"seed={self.seed}; use a non-negative integer")
        if self.image_size < 8 or self.image_size % 2:
            raise ConfigError(f"image_size={self.image_size}; use an even size >= 8 px (64, 128, 256)")
        validate_split_settings(self.val_fraction, self.test_fraction)
        object.__setattr__(self, "out", Path(self.out))
        from causalnav.sim.registry import env_id_for

        object.__setattr__(self, "env_id", env_id_for(self.world))
        from causalnav.sim.registry import check_workers_for

        check_workers_for(self.env_id, self.workers)
        object.__setattr__(self, "weather", _resolve_weather(self.weather))
        if self.flight_fn == LEGACY_DEFAULT_FLIGHT_FN:
            object.__setattr__(self, "flight_fn", DEFAULT_FLIGHT_FN)
        if self.flight_fn != DEFAULT_FLIGHT_FN and ":" not in self.flight_fn:
            raise ConfigError(
                f"flight_fn={self.flight_fn!r}; give {DEFAULT_FLIGHT_FN!r} or 'module:function'")
        if self.flight_fn == DEFAULT_FLIGHT_FN:
            from causalnav.tasks.protocol import task_names

            if self.task not in task_names():
                raise ConfigError(
                    f"unknown task {self.task!r}; known tasks: {', '.join(task_names())}"
                )
            self.resolved_expert()  # a bad expert dict fails here, naming the field
        self.noise_config()  # a negative noise level fails here
        if self.noise > 0 and self.flight_fn != DEFAULT_FLIGHT_FN:
            raise ConfigError(f"--noise is injected into the expert's flight; flight_fn "
                              f"{self.flight_fn!r} flies its own")
        if self.task_options():
            from causalnav.tasks.protocol import make_task

            make_task(self.task, self.task_options())  # an offset out of view fails here

    def noise_config(self) -> Any:
        """The :class:`~causalnav.expert.shadow.NoiseConfig` of ``noise`` and ``noise_hold``."""
        from causalnav.expert.shadow import NoiseConfig

        return NoiseConfig(sigma=self.noise, hold_s=self.noise_hold)

    def task_options(self) -> dict[str, Any]:
        """Fields of the task's config set by the collection (``start_yaw_offset``,
        ``target_size``), only those away from the task's defaults."""
        from causalnav.tasks.protocol import task_names, task_option_names

        options: dict[str, Any] = {}
        known = task_option_names(self.task) if self.task in task_names() else frozenset()
        if self.start_yaw_offset and "min_bearing_deg" in known:  # a task with a static target
            options["min_bearing_deg"] = float(self.start_yaw_offset)
        if self.target_size != TARGET_SIZE_M and "target_size" in known:  # static, chase, hiking, ...
            options["target_size"] = float(self.target_size)
        return options

    def resolved_expert(self) -> Any:
        """``expert`` for the flight function: ``ExpertConfig()`` when ``None`` and a dict turned into an
        ``ExpertConfig`` (``ExpertConfig.from_dict``) when the expert flies (the default ``flight_fn``)."""
        if self.flight_fn != DEFAULT_FLIGHT_FN:
            return self.expert
        if self.expert is None:
            return _default_expert()
        if isinstance(self.expert, dict):
            from causalnav.expert import ExpertConfig

            return ExpertConfig.from_dict(self.expert)
        return self.expert

    def dataset_config(self) -> dict[str, Any]:
        """What identifies the dataset (stored in the manifest; workers and paths excluded)."""
        from causalnav.sim.registry import ENV_WORLDS

        return {
            "task": self.task, "world": ENV_WORLDS[self.env_id], "env_id": self.env_id,
            "weather": self.weather, "image_size": self.image_size, "seed": self.seed,
            "episodes": self.episodes, "expert": _as_dict(self.resolved_expert()),
            FLIGHT_FN_KEY: self.flight_fn,
            # only when set, so that datasets collected before these options resume
            **({"noise": self.noise_config().to_dict()} if self.noise > 0 else {}),
            **({"task_options": self.task_options()} if self.task_options() else {}),
        }


@dataclass(frozen=True)
class SlotJob:
    """One slot to fill, sent to a worker (picklable)."""

    root: str
    slot: int
    seed: int
    env_id: str
    task: str
    weather: str
    image_size: int
    expert: Any
    max_attempts: int
    split: str
    flight_fn: str
    noise: Any = None
    task_options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SlotResult:
    """What a worker reports: the entry written (``None`` when every attempt failed), the
    reasons of all attempts, and the image size."""

    slot: int
    entry: EpisodeEntry | None
    reasons: tuple[str, ...]
    image_size: tuple[int, int] | None
    seconds: float


def _attempt_flier(job: SlotJob) -> Callable[[int], Any]:
    """What attempt ``j`` of ``job``'s slot flies: the expert on this process's env (kept across
    slots, :func:`causalnav.sim.registry.cached_env`), or the ``module:function`` pilot."""
    if job.flight_fn != DEFAULT_FLIGHT_FN:
        fly = _flight_fn(job.flight_fn)
        return lambda attempt: fly(job.env_id, job.task, episode_seed(job.seed, job.slot, attempt),
                                   weather=job.weather, image_size=job.image_size, expert=job.expert)
    from causalnav.data.record import expert_steps, record_expert_flight
    from causalnav.expert import ExpertConfig
    from causalnav.sim.registry import cached_env

    expert = job.expert if isinstance(job.expert, ExpertConfig) else ExpertConfig.from_dict(_as_dict(job.expert))
    env = cached_env(job.env_id, task=job.task, weather=job.weather, image_size=job.image_size,
                     max_steps=expert_steps(expert), task_options=job.task_options)
    return lambda attempt: record_expert_flight(env, job.env_id, episode_seed(job.seed, job.slot, attempt),
                                                expert=expert, weather=job.weather,
                                                image_size=job.image_size, noise=job.noise)


def fly_slot(job: SlotJob) -> SlotResult:
    """Fly attempts 0.. of ``job.slot`` (episode seed ``episode_seed(seed, slot, attempt)``)
    until one is kept (:func:`causalnav.tasks.engine.fly_attempts`); write it; return the result."""
    from causalnav.tasks.engine import fly_attempts

    start = time.perf_counter()
    flown = fly_attempts(_attempt_flier(job), keep=lambda r: r.episode is not None,
                         max_attempts=job.max_attempts)
    reasons = tuple(str(r.reason) for r in flown.tried)
    if flown.kept is None or flown.kept.episode is None or flown.attempt is None:
        return SlotResult(job.slot, None, reasons, None, time.perf_counter() - start)
    episode = flown.kept.episode
    entry = write_episode_group(Path(job.root), job.slot, episode,
                                seed=episode_seed(job.seed, job.slot, flown.attempt),
                                attempt=flown.attempt, split=job.split, failures=reasons[:-1])
    return SlotResult(job.slot, entry, reasons, episode.image_size, time.perf_counter() - start)


def _failure(config: CollectConfig, result: SlotResult) -> ConfigError:
    counts = ", ".join(f"{r} x{n}" for r, n in Counter(result.reasons).most_common())
    return ConfigError(
        f"task {config.task!r} in world {config.world!r} ({config.env_id}): slot {result.slot} got "
        f"no kept episode in {config.max_attempts} attempts ({counts}); this world cannot host "
        "these episodes: try another --seed or --world, or raise --max-attempts"
    )


def _stored_config(config: CollectConfig) -> dict[str, Any]:
    """``config.dataset_config()``, in the form a dataset already in the folder stores it when
    that is the same collection written by an older causalnav (``flight_fn`` under its old key
    ``pilot``, the expert's legacy name, expert settings added since at their defaults), so such
    a dataset resumes."""
    wanted = config.dataset_config()
    if not manifest_path(config.out).is_file():
        return wanted
    try:
        stored = read_manifest(config.out).config
    except DataError:
        return wanted
    key = FLIGHT_FN_KEY
    if FLIGHT_FN_KEY not in stored and LEGACY_FLIGHT_FN_KEY in stored:  # written before the rename
        key = LEGACY_FLIGHT_FN_KEY
        wanted[key] = wanted.pop(FLIGHT_FN_KEY)
    if wanted[key] == DEFAULT_FLIGHT_FN:
        if stored.get(key) == LEGACY_DEFAULT_FLIGHT_FN:
            wanted[key] = LEGACY_DEFAULT_FLIGHT_FN
        # expert settings added since (yaw rule, ...) match a stored config without them when
        # they keep their defaults: the same expert flew
        defaults = _as_dict(_default_expert())
        old, new = stored.get("expert"), wanted["expert"]
        if isinstance(old, dict):
            wanted["expert"] = {k: v for k, v in new.items()
                                if k in old or k not in defaults or v != defaults[k]}
    return wanted


def collect(config: CollectConfig, on_result: Callable[[SlotResult], None] | None = None) -> Path:
    """Fill every slot of the dataset at ``config.out`` (resuming what is there); return the folder.

    ``on_result`` sees each slot's result as it lands (a caller's own progress display).
    Raises ``ConfigError`` when the folder holds a dataset made with another config or when a
    slot gets no kept episode in ``max_attempts`` attempts.
    """
    from causalnav.data.progress import CollectProgress

    expert = config.resolved_expert()
    writer = DatasetWriter(config.out, _stored_config(config), requested_episodes=config.episodes,
                           val_fraction=config.val_fraction, split_seed=config.seed,
                           test_fraction=config.test_fraction)
    todo = [k for k in range(config.episodes) if k not in writer.finished_slots]
    jobs = [
        SlotJob(root=str(config.out), slot=k, seed=config.seed, env_id=config.env_id,
                task=config.task, weather=config.weather, image_size=config.image_size,
                expert=expert, max_attempts=config.max_attempts, split=writer.split_of(k),
                flight_fn=config.flight_fn,
                noise=config.noise_config() if config.noise > 0 else None,
                task_options=config.task_options())
        for k in todo
    ]
    results = run_jobs(fly_slot, jobs, config.workers, config.ray_address)
    with CollectProgress(total=config.episodes, done=config.episodes - len(todo),
                         enabled=config.progress) as progress:
        for result in results:
            progress.update(result)
            if result.entry is None:
                raise _failure(config, result)
            assert result.image_size is not None
            writer.record(result.entry, result.image_size)
            if on_result is not None:
                on_result(result)
    return config.out
