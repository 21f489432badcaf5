"""The Task protocol and its registry.

A task places markers and judges success. The env calls `task.reset(env, rng)` after the world and
the drone are placed, and `task.step(env) -> (reward, terminated, info_update)` after each control
step. Implementations live in `causalnav.expert.tasks` (imported lazily by `make_task`) and register
themselves with `@register_task("static")`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from causalnav.errors import ConfigError, unknown_name

#: Module holding the task implementations; imported the first time a name is resolved.
TASKS_MODULE = "causalnav.expert.tasks"


@runtime_checkable
class Task(Protocol):
    """What the env needs from a task. `name` is saved with every episode."""

    name: str

    def reset(self, env: Any, rng: np.random.Generator) -> None:
        """Place markers for a new episode (`env` is the unwrapped `CausalNavEnv`)."""

    def step(self, env: Any) -> tuple[float, bool, dict[str, Any]]:
        """After one control step: (reward, terminated, extra info entries)."""


TASKS: dict[str, Callable[..., Task]] = {}
T = TypeVar("T", bound=Callable[..., Task])


def register_task(name: str) -> Callable[[T], T]:
    """Class/factory decorator: `@register_task("static")` makes `make_task("static")` build it."""

    def deco(factory: T) -> T:
        if name in TASKS and TASKS[name] is not factory:
            raise ConfigError(f"task {name!r} is registered twice")
        TASKS[name] = factory
        return factory

    return deco


def _load_implementations() -> None:
    try:
        importlib.import_module(TASKS_MODULE)
    except ModuleNotFoundError as err:
        if err.name != TASKS_MODULE:
            raise


def task_names() -> list[str]:
    """Registered task names (after loading the implementations)."""
    _load_implementations()
    return sorted(TASKS)


def make_task(task: str | Task, **kwargs: Any) -> Task:
    """Resolve a task name (or pass a Task object through) to a Task; unknown names list the known ones."""
    if not isinstance(task, str):
        if not isinstance(task, Task):
            raise ConfigError(f"task={task!r} is neither a task name nor an object with name, reset() and step()")
        return task
    if task not in TASKS:
        _load_implementations()
    if task not in TASKS:
        raise unknown_name("task", task, TASKS)
    return TASKS[task](**kwargs)
