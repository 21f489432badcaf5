"""The Task protocol and its registry: what the env (and every pilot) needs from a scenario.

A task places markers and judges success. The env calls ``task.reset(env, rng)`` after the world
and the drone are placed, and ``task.step(env) -> (reward, terminated, info_update)`` after each
control step. The scenarios register themselves with ``@register_task("static")`` when
:mod:`causalnav.tasks` is imported (``import causalnav`` does so), so the simulator knows this
protocol and nothing of the implementations.

Besides the protocol, a task exposes the *guidance* a planning pilot (the expert) reads from it,
all in the world frame, metres: ``goal`` (where to fly, ``(3,)`` or None), ``goal_radius``
(reach any free point within this distance of the goal, or None), ``face`` (what the camera
should face, ``(3,)`` or None), ``route`` (a fixed path to follow, a
:class:`~causalnav.planning.spline.SplinePath`, or None), ``keep_visible`` (keep the target in
the camera's view while planning), ``phase`` (index of the current marker), ``success`` and
``failure`` (None, or the reason its placement or the episode failed).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from causalnav.errors import ConfigError, unknown_name

# The protocol itself lives beside the env contract, where ``sim`` types its ``task`` without
# importing upward; this module is its registry and keeps the name importable from here.
from causalnav.sim.contract import Task

__all__ = ["TASKS", "Task", "make_task", "register_task", "task_names"]

TASKS: dict[str, Callable[..., Task]] = {}
T = TypeVar("T", bound=Callable[..., Task])


def register_task(name: str) -> Callable[[T], T]:
    """Class/factory decorator: ``@register_task("static")`` makes ``make_task("static")`` build it."""

    def deco(factory: T) -> T:
        if name in TASKS and TASKS[name] is not factory:
            raise ConfigError(f"task {name!r} is registered twice")
        TASKS[name] = factory
        return factory

    return deco


def task_names() -> list[str]:
    """Registered task names."""
    return sorted(TASKS)


def task_option_names(task: str) -> frozenset[str]:
    """The options (config fields) of the registered task ``task``, e.g. ``target_size``."""
    import dataclasses

    config = getattr(make_task(task), "config", None)
    return frozenset(f.name for f in dataclasses.fields(config)) if dataclasses.is_dataclass(config) else frozenset()


def make_task(task: str | Task, options: dict[str, Any] | None = None, **kwargs: Any) -> Task:
    """Resolve a task name (or pass a Task object through) to a Task; unknown names list the
    known ones. ``options`` change fields of the named task's default config (e.g.
    ``{"min_bearing_deg": 20}``; an unknown field raises ``ConfigError`` naming the fields)."""
    if not isinstance(task, str):
        if not isinstance(task, Task):
            raise ConfigError(f"task={task!r} is neither a task name nor an object with name, reset() and step()")
        return task
    if task not in TASKS:
        raise unknown_name("task", task, TASKS)
    made = TASKS[task](**kwargs)
    if options:
        import dataclasses

        config = getattr(made, "config", None)
        fields = {f.name for f in dataclasses.fields(config)} if dataclasses.is_dataclass(config) else set()
        unknown = sorted(set(options) - fields)
        if unknown:
            raise ConfigError(f"task {task!r} has no option(s) {unknown}; its options: {sorted(fields)}")
        made.config = dataclasses.replace(config, **options)  # type: ignore[attr-defined]
    return made
