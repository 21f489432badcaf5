"""Presets of ``causalnav reproduce``: versioned TOML files that say how big each stage is.

``smoke``, ``quick``, ``table4``, ``table4-static``, ``table4-bc``, ``recover`` and ``paper`` ship in ``causalnav/reproduce/presets/``; a path to a file
of the same form works too (copy one and edit it). :func:`load_preset` validates every key:
an unknown one is named with the allowed ones.

A preset's ``[data] yaw`` list decides the protocols: data recorded with ``yaw = "target"``
(the paper's) is flown under the ``paper`` protocol, data recorded with ``"velocity"`` under
``free`` (see :mod:`causalnav.pilots`).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError, DataError
from causalnav.sim.contract import TARGET_SIZE_M

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PRESET_VERSION = 1
PRESET_NAMES = ("smoke", "quick", "table4", "table4-static", "table4-bc", "paper", "recover")
#: The protocol each recording yaw rule is flown under.
PROTOCOL_OF_YAW = {"target": "paper", "velocity": "free"}


def _strings(owner: str, name: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"[{owner}] {name} = {value!r} must be a list of strings")
    return tuple(value)


def _positive(owner: str, name: str, value: Any, zero: bool = False) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < (0 if zero else 1):
        raise ConfigError(f"[{owner}] {name} = {value!r} must be an integer >= {0 if zero else 1}")
    return value


def _seed_list(name: str, value: Any, owner: str = "train", empty: bool = False) -> tuple[int, ...]:
    if not isinstance(value, list | tuple) or not (value or empty):
        raise ConfigError(f"[{owner}] {name} = {value!r} must be a {'' if empty else 'non-empty '}list of integers")
    return tuple(_positive(owner, name, s, zero=True) for s in value)


def _per_task(owner: str, name: str, value: Any, tasks: tuple[str, ...] | None,
              check: Any) -> dict[str, Any]:
    """A table of task -> setting (``check(key, v)`` validates and converts each), keyed by
    registered tasks (and, when ``tasks`` is given, tasks the preset collects)."""
    from causalnav.tasks.protocol import task_names

    if not isinstance(value, dict):
        raise ConfigError(f"[{owner}] {name} = {value!r} must be a table of task -> setting, "
                          f"e.g. {name} = {{ static = ... }}")
    out: dict[str, Any] = {}
    for task, v in value.items():
        if task not in task_names():
            raise ConfigError(f"[{owner}] {name}: unknown task {task!r}; known: {', '.join(task_names())}")
        if tasks is not None and task not in tasks:
            raise ConfigError(f"[{owner}] {name} names {task!r}, which [data] tasks does not collect "
                              f"({', '.join(tasks)}); remove it or add the task")
        out[task] = check(f"{name}.{task}", v)
    return out


@dataclass(frozen=True)
class DataStage:
    """What to collect: every task x world x yaw rule is one dataset of ``episodes`` episodes
    (``task_episodes``: a task's own number instead, e.g. ``task_episodes = { hiking = 60 }``
    for a task whose episodes are long; see :meth:`episodes_for`)."""

    tasks: tuple[str, ...] = ("static",)
    worlds: tuple[str, ...] = ("forest",)
    episodes: int = 4
    image_size: int = 32
    weather: str = "clear"
    yaw: tuple[str, ...] = ("target", "velocity")
    workers: int = 2
    noise: float = 0.0
    noise_hold: float = 0.5
    start_yaw_offset: float = 0.0
    target_size: float = TARGET_SIZE_M
    task_episodes: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from causalnav.expert.shadow import NoiseConfig
        from causalnav.models.conv_head import conv_output_shape
        from causalnav.sim.registry import ENV_WORLDS
        from causalnav.tasks.protocol import task_names
        from causalnav.weather import resolve_weather_name

        for name in ("tasks", "worlds", "yaw"):
            object.__setattr__(self, name, _strings("data", name, getattr(self, name)))
        for task in self.tasks:
            if task not in task_names():
                raise ConfigError(f"[data] tasks: unknown task {task!r}; known: {', '.join(task_names())}")
        worlds = set(ENV_WORLDS.values())
        for world in self.worlds:
            if world not in worlds:
                raise ConfigError(f"[data] worlds: unknown world {world!r}; known: {', '.join(sorted(worlds))}")
        for rule in self.yaw:
            if rule not in PROTOCOL_OF_YAW:
                raise ConfigError(f"[data] yaw: {rule!r} is not one of {', '.join(PROTOCOL_OF_YAW)}")
        _positive("data", "episodes", self.episodes)
        object.__setattr__(self, "task_episodes", _per_task("data", "task_episodes", self.task_episodes, self.tasks,
                                                            lambda name, v: _positive("data", name, v)))
        _positive("data", "workers", self.workers)
        conv_output_shape(_positive("data", "image_size", self.image_size))
        resolve_weather_name(self.weather)
        NoiseConfig(sigma=self.noise, hold_s=self.noise_hold)
        from causalnav.tasks.static import StaticConfig

        StaticConfig(min_bearing_deg=self.start_yaw_offset, target_size=self.target_size)

    def episodes_for(self, task: str) -> int:
        """Episodes of ``task``'s datasets: its ``task_episodes``, else ``episodes``."""
        return self.task_episodes.get(task, self.episodes)


@dataclass(frozen=True)
class TrainStage:
    """Every model x seed on every dataset (the paper's protocol, sizes from here).

    ``settings`` are the model settings of ``train --set`` for every model (a TOML inline table,
    e.g. ``settings = { readout = "keypoints" }``). ``task_seeds`` gives a task its own training
    seeds instead of ``seeds`` (e.g. ``task_seeds = { static = [0, 1] }``: two seeds where the
    claims are judged, ``seeds`` for the other tasks); see :meth:`seeds_for`. ``workers``: runs
    trained at once, each in its own process with one torch thread (``python
    benchmarks/train_throughput.py --runs-at-once`` measures it against one run on two threads);
    ``1`` trains them one after another on torch's default threads. ``augment``: training
    augmentations of every run (``train --augment``); ``["photometric"]`` is an ablation of the
    clear-weather protocol (the data stay clear): compare it with the same preset without it.
    ``val_stride``: records between validation (and test) windows (``train --val-stride``; 0:
    train's default, ``min(window, 8)``); ``val_stride = window`` scores every held-out frame
    once instead of ``window / 8`` times, for a fraction of the validation time."""

    models: tuple[str, ...] = ("ncp", "cnn")
    seeds: tuple[int, ...] = (0,)
    epochs: int = 1
    window: int = 32
    stride: int = 8
    batch_size: int = 8
    label: str = "displacement"
    settings: dict[str, Any] = field(default_factory=dict)
    task_seeds: dict[str, tuple[int, ...]] = field(default_factory=dict)
    workers: int = 1
    augment: tuple[str, ...] = ()
    val_stride: int = 0

    def __post_init__(self) -> None:
        from causalnav.data.windows import check_label_kind
        from causalnav.models import MODEL_NAMES
        from causalnav.training.config import check_augment

        check_label_kind(self.label)
        if not isinstance(self.settings, dict):
            raise ConfigError(f"[train] settings = {self.settings!r} must be a table of model settings, "
                              'e.g. settings = { readout = "keypoints" }')
        object.__setattr__(self, "settings", dict(self.settings))
        object.__setattr__(self, "models", _strings("train", "models", self.models))
        for model in self.models:
            if model not in MODEL_NAMES:
                raise ConfigError(f"[train] models: unknown model {model!r}; known: {', '.join(MODEL_NAMES)}")
        object.__setattr__(self, "augment", check_augment(_strings("train", "augment", self.augment),
                                                          "[train] augment = "))
        object.__setattr__(self, "seeds", _seed_list("seeds", self.seeds))
        object.__setattr__(self, "task_seeds", _per_task("train", "task_seeds", self.task_seeds, None, _seed_list))
        for name in ("epochs", "window", "stride", "batch_size", "workers"):
            _positive("train", name, getattr(self, name))
        _positive("train", "val_stride", self.val_stride, zero=True)

    def seeds_for(self, task: str) -> tuple[int, ...]:
        """The training seeds of the runs on ``task``'s data: its ``task_seeds``, else ``seeds``."""
        return self.task_seeds.get(task, self.seeds)


@dataclass(frozen=True)
class EvaluateStage:
    """Closed-loop cells flown by every trained run (on the cells of its task) and the baselines.

    ``ood``: out-of-distribution cells (:mod:`causalnav.evaluation.ood`), flown the same way;
    a name may give the world it is flown in (``static-clear@neighborhood``), else the run's
    training world; ``["ood"]`` is the follow-up paper's set (neighborhood, dusk, snow, noise,
    motion blur, 25-40 m targets). ``causalnav table ood`` and the report compare them with
    ``static-clear``. ``ood_seeds``: the training seeds whose runs fly the ``ood`` cells (empty:
    every seed), e.g. ``[0]`` for one run per family where the budget is short."""

    cells: tuple[str, ...] = ("static-clear",)
    ood: tuple[str, ...] = ()
    ood_seeds: tuple[int, ...] = ()
    trials: int = 2
    baselines: tuple[str, ...] = ("expert", "straight", "forward")
    interventions: tuple[str, ...] = ()
    workers: int = 2
    video: int = 1

    def __post_init__(self) -> None:
        from causalnav.evaluation.cells import resolve_cells
        from causalnav.evaluation.interventions import INTERVENTIONS
        from causalnav.evaluation.ood import cells_by_world
        from causalnav.pilots import BASELINES

        for name in ("cells", "baselines", "interventions", "ood"):
            object.__setattr__(self, name, _strings("evaluate", name, getattr(self, name)))
        resolve_cells(self.cells)
        if self.ood:
            cells_by_world(self.ood, "forest")
        for b in self.baselines:
            if b not in BASELINES:
                raise ConfigError(f"[evaluate] baselines: {b!r} is not one of {', '.join(BASELINES)}")
        for i in self.interventions:
            if i not in INTERVENTIONS:
                raise ConfigError(f"[evaluate] interventions: {i!r} is not one of {', '.join(INTERVENTIONS)}")
        object.__setattr__(self, "ood_seeds", _seed_list("ood_seeds", self.ood_seeds, "evaluate", empty=True))
        _positive("evaluate", "trials", self.trials)
        _positive("evaluate", "workers", self.workers)
        _positive("evaluate", "video", self.video, zero=True)


@dataclass(frozen=True)
class AnalysisStage:
    """Saliency (``frames`` per figure), attention (at most ``attention_frames`` frames per
    model x weather) and the causal coefficients of the continuous-time runs."""

    frames: int = 4
    attention_frames: int = 40
    weathers: tuple[str, ...] = ("clear", "fog")

    def __post_init__(self) -> None:
        from causalnav.weather import resolve_weather_name

        object.__setattr__(self, "weathers", _strings("analysis", "weathers", self.weathers))
        for w in self.weathers:
            resolve_weather_name(w)
        _positive("analysis", "frames", self.frames)
        _positive("analysis", "attention_frames", self.attention_frames)


@dataclass(frozen=True)
class DaggerStage:
    """DAgger rounds from every run trained on ``velocity`` data (flown under ``free``), on the
    evaluation cells of its task, with ``[evaluate]``'s trials and seed; ``rounds = 0``: none."""

    rounds: int = 0
    episodes: int = 10
    epochs: int = 2
    beta: float = 0.5
    beta_decay: float = 0.5
    hold: float = 1.0

    def __post_init__(self) -> None:
        _positive("dagger", "rounds", self.rounds, zero=True)
        for name in ("episodes", "epochs"):
            _positive("dagger", name, getattr(self, name))
        for name in ("beta", "beta_decay"):
            if not (isinstance(getattr(self, name), int | float) and 0 <= getattr(self, name) <= 1):
                raise ConfigError(f"[dagger] {name} = {getattr(self, name)!r} must be in [0, 1]")
        if not (isinstance(self.hold, int | float) and self.hold > 0):
            raise ConfigError(f"[dagger] hold = {self.hold!r} must be a positive number of seconds")


STAGE_TYPES = {"data": DataStage, "train": TrainStage, "evaluate": EvaluateStage, "dagger": DaggerStage,
               "analysis": AnalysisStage}


@dataclass(frozen=True)
class Preset:
    """A whole reproduction: its name, the seed, and the size of every stage."""

    name: str
    version: int = PRESET_VERSION
    description: str = ""
    seed: int = 0
    data: DataStage = field(default_factory=DataStage)
    train: TrainStage = field(default_factory=TrainStage)
    evaluate: EvaluateStage = field(default_factory=EvaluateStage)
    dagger: DaggerStage = field(default_factory=DaggerStage)
    analysis: AnalysisStage = field(default_factory=AnalysisStage)

    def __post_init__(self) -> None:
        if self.version != PRESET_VERSION:
            raise ConfigError(f"preset {self.name!r} has version {self.version!r}; this causalnav "
                              f"reads version {PRESET_VERSION}: start from a shipped preset")
        _positive("preset", "seed", self.seed, zero=True)
        stray = sorted(set(self.train.task_seeds) - set(self.data.tasks))
        if stray:
            raise ConfigError(f"[train] task_seeds names {', '.join(map(repr, stray))}, which [data] tasks "
                              f"does not collect ({', '.join(self.data.tasks)}); remove it or add the task")
        from causalnav.models.config import ModelConfig

        for model in self.train.models:  # the settings must mean something to every model
            try:
                ModelConfig.create(model, self.data.image_size, **self.train.settings)
            except ConfigError as err:
                raise ConfigError(f"[train] settings {self.train.settings!r} for model {model!r}: {err}") from None

    @property
    def protocols(self) -> tuple[str, ...]:
        return tuple(PROTOCOL_OF_YAW[y] for y in self.data.yaw)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        """The preset as TOML (what ``reproduce`` stores in its output folder)."""
        lines = [f"name = {_toml(self.name)}", f"version = {self.version}",
                 f"description = {_toml(self.description)}", f"seed = {self.seed}"]
        for stage in STAGE_TYPES:
            lines += ["", f"[{stage}]"]
            lines += [f"{k} = {_toml(v)}" for k, v in dataclasses.asdict(getattr(self, stage)).items()]
        return "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return repr(value)


def preset_from_dict(raw: dict[str, Any], source: str) -> Preset:
    """Build and validate a preset from parsed TOML; unknown keys are named with the allowed ones."""
    top = {f.name for f in dataclasses.fields(Preset)}
    unknown = sorted(set(raw) - top)
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {unknown}; allowed at the top: {sorted(top)}")
    if "name" not in raw:
        raise ConfigError(f"{source}: the preset needs a name")
    kwargs: dict[str, Any] = {k: v for k, v in raw.items() if k not in STAGE_TYPES}
    for stage, cls in STAGE_TYPES.items():
        section = raw.get(stage, {})
        if not isinstance(section, dict):
            raise ConfigError(f"{source}: [{stage}] must be a table")
        allowed = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(section) - allowed)
        if bad:
            raise ConfigError(f"{source}: unknown key(s) {bad} in [{stage}]; allowed: {sorted(allowed)}")
        kwargs[stage] = cls(**section)
    return Preset(**kwargs)


def preset_descriptions() -> dict[str, str]:
    """Each shipped preset's ``description`` (its sizes and time), read from its file: the one
    place they are written (``causalnav reproduce --help`` lists them)."""
    folder = resources.files("causalnav.reproduce").joinpath("presets")
    return {name: tomllib.loads(folder.joinpath(f"{name}.toml").read_text()).get("description", "")
            for name in PRESET_NAMES}


def load_preset(name_or_path: str | Path) -> Preset:
    """A shipped preset by name, or a TOML file by path."""
    text: str
    source = str(name_or_path)
    if str(name_or_path) in PRESET_NAMES:
        text = resources.files("causalnav.reproduce").joinpath(f"presets/{name_or_path}.toml").read_text()
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigError(f"unknown preset {source!r}: give one of {', '.join(PRESET_NAMES)} or the "
                              "path of a preset file (copy one from causalnav/reproduce/presets/)")
        text = path.read_text()
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DataError(f"{source} is not valid TOML ({err})") from err
    return preset_from_dict(raw, source)
