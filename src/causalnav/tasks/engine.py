"""The episode engine: every seeded flight (collection, evaluation, DAgger) goes through here.

:func:`fly_episode` flies one episode of an env with a pilot and observers (a recorder, a video
writer, an intervention, a shadow labeller) through :func:`~causalnav.tasks.rollout.rollout`
and returns a :class:`Flight`: the :class:`~causalnav.tasks.rollout.Outcome`, whether the task
could be placed, and the observers, holding what they gathered.

:func:`fly_attempts` is the one attempt loop: attempt ``j = 0, 1, ...`` flies until one is kept
(``keep``), at most ``max_attempts`` times. What an attempt flies, and with which seed, is the
caller's (collection and evaluation derive their attempt seeds differently, and keep different
attempts: collection the expert's successes, evaluation any attempt whose task was placed).

The env is reused across episodes (one per worker process, see
:func:`causalnav.sim.registry.cached_env`): ``env.reset(seed=...)`` resets the drone, the
controller, the sensors and the task, so an episode does not depend on the ones flown before it
on the same env (``tests/tasks/test_engine.py`` checks it record by record).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from causalnav.errors import ConfigError
from causalnav.tasks.rollout import Observer, Outcome, Pilot, rollout

if TYPE_CHECKING:
    import gymnasium as gym

R = TypeVar("R")
O = TypeVar("O", bound=Observer)  # noqa: E741


@dataclass(frozen=True)
class Flight(Generic[O]):
    """One flown episode.

    Attributes:
        outcome: how it ended.
        placed: False when the task could not be placed (no step was flown, ``outcome.reason``
            is the placement failure): such an attempt does not count as a flight.
        seed: the episode seed it was reset with; options: the reset options (``world_seed``).
        observers: the observers, in the order given, holding what they gathered.
    """

    outcome: Outcome
    placed: bool
    seed: int
    options: dict[str, Any] | None
    observers: tuple[O, ...]


def fly_episode(env: gym.Env[dict[str, Any], Any], pilot: Pilot, seed: int, *,
                options: dict[str, Any] | None = None, observers: Sequence[O] = (),
                max_steps: int | None = None) -> Flight[O]:
    """Fly one episode of ``env`` (made with a task) with ``pilot``, reset with ``seed`` and
    ``options``; every observer sees each step before its action is applied."""
    outcome = rollout(env, pilot, seed=int(seed), options=options, observers=observers,
                      max_steps=max_steps)
    task = getattr(env.unwrapped, "task", None)
    placed = not (outcome.steps == 0 and task is not None and getattr(task, "failure", None) is not None)
    return Flight(outcome=outcome, placed=placed, seed=int(seed), options=options,
                  observers=tuple(observers))


@dataclass(frozen=True)
class Attempts(Generic[R]):
    """What :func:`fly_attempts` flew: ``tried`` holds every attempt's result in order; ``kept``
    is the last of them when it was kept (its index ``attempt``), else None (all failed)."""

    tried: tuple[R, ...]
    kept: R | None
    attempt: int | None


def fly_attempts(fly: Callable[[int], R], *, keep: Callable[[R], bool], max_attempts: int) -> Attempts[R]:
    """Fly attempt ``0, 1, ...`` (``fly(j)``) until ``keep(result)`` holds, at most
    ``max_attempts`` attempts."""
    if isinstance(max_attempts, bool) or not isinstance(max_attempts, int) or max_attempts < 1:
        raise ConfigError(f"max_attempts={max_attempts!r}; use at least 1 attempt")
    tried: list[R] = []
    for attempt in range(max_attempts):
        result = fly(attempt)
        tried.append(result)
        if keep(result):
            return Attempts(tuple(tried), result, attempt)
    return Attempts(tuple(tried), None, None)


def placed(flight: Flight[Any]) -> bool:
    """``keep`` of an attempt loop that counts every flight whose task was placed."""
    return flight.placed
