"""What a closed-loop evaluation flies: :class:`EvalConfig`, the seeds, the resolved pilots and
the trial jobs sent to the workers.

Seeds: trial ``k``, attempt ``j`` flies episode seed ``2**32 + s`` in world ``2**31 + w`` with
``(s, w)`` drawn from ``SeedSequence([seed, k, j, EVAL_STREAM])`` (:func:`trial_seeds`; a backend
without procedural worlds, AirSim, has one map: there the seed only places the start).
Collection seeds are uint32 and collection worlds derive 31-bit seeds, so evaluation starts and
worlds are disjoint from every collection's by construction; the same ``seed`` gives the same
worlds and starts to every pilot.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError
from causalnav.evaluation.cells import resolve_cells
from causalnav.evaluation.interventions import check_intervention
from causalnav.parallel import check_workers
from causalnav.pilots import BASELINES, check_protocol, is_run_spec

#: Sub-stream of the evaluation seeds.
EVAL_STREAM = 0xE7A1
#: Evaluation episode seeds start here (collection seeds are below 2**32).
EVAL_SEED_OFFSET = 2**32
#: Evaluation world seeds start here (collection worlds are below 2**31).
EVAL_WORLD_OFFSET = 2**31
#: Image side of pilots that do not look (the expert and the blind baselines), px.
BLIND_IMAGE_SIZE = 32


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
        target_size: edge of the tasks' red cube (static tasks, chase, hiking), m (None: the task's 0.5; give the size
            the run's data was collected with, ``collect --target-size``).
        target_distance: ``(low, high)`` m from the start of the static tasks' cube (None: each
            task's own, static 8-24 m; the range test: 25-40, or the ``static-far`` cells), within
            what the world allows (:func:`causalnav.tasks.far.check_target_distance`); saved in
            each cell's ``settings.json`` (``task_options``).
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
    target_size: float | None = None
    target_distance: tuple[float, float] | None = None
    env_id: str = field(init=False)

    def __post_init__(self) -> None:
        from causalnav.sim.registry import check_workers_for, env_id_for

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
        object.__setattr__(self, "env_id", env_id_for(self.world))
        check_workers_for(self.env_id, self.workers)
        for cell in resolve_cells(self.cells):  # unknown cells fail here
            check_intervention(self.intervention, cell.task)
        if not self.intervention_s >= 0:
            raise ConfigError(f"intervention_s={self.intervention_s!r}; give seconds >= 0")
        if self.target_size is not None:
            from causalnav.sim.contract import check_marker_size

            check_marker_size(self.target_size, f"target size {self.target_size!r}", " (the paper's voxel: 1.0)")
        if self.target_distance is not None:
            from causalnav.evaluation.interventions import STATIC_TASKS
            from causalnav.tasks.far import check_target_distance

            object.__setattr__(self, "target_distance", check_target_distance(self.target_distance))
            other = sorted({c.name for c in resolve_cells(self.cells) if c.task not in STATIC_TASKS})
            if other:
                raise ConfigError(f"target distance {self.target_distance} moves a static target; cell(s) "
                                  f"{', '.join(other)} have none (use cells of {', '.join(STATIC_TASKS)})")

    def task_options(self, task: str) -> dict[str, Any]:
        """The task options of ``task``'s cells (the target size of every task that has the
        option, chase and hiking too; the distance of the static-target tasks; only those set,
        so that settings stay as before the options)."""
        from causalnav.evaluation.interventions import STATIC_TASKS
        from causalnav.sim.contract import TARGET_SIZE_M
        from causalnav.tasks.protocol import task_option_names

        options: dict[str, Any] = {}
        if (self.target_size is not None and self.target_size != TARGET_SIZE_M
                and "target_size" in task_option_names(task)):  # the static tasks, chase, hiking
            options["target_size"] = float(self.target_size)
        if task not in STATIC_TASKS:
            return options
        if self.target_distance is not None:
            from causalnav.tasks.far import distance_options

            options.update(distance_options(self.target_distance))
        return options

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
    task_options: dict[str, Any] = field(default_factory=dict)


def resolve_pilot(spec: str, image_size: int | None, protocol: str) -> PilotSpec:
    """Check a pilot spec in the main process (a missing run fails here, warnings show once)."""
    if not is_run_spec(spec):
        return PilotSpec(spec, spec, image_size or BLIND_IMAGE_SIZE, {"pilot": spec})
    from causalnav.pilots import PolicyPilot, load_policy_run

    run = load_policy_run(spec, baselines=BASELINES)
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


