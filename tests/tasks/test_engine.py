"""The episode engine: one env reused across episodes flies each episode as a fresh env would.

Collection and evaluation keep one env per worker process (``cached_env``); the env caches
compiled worlds, and the controller, lidar, markers, weather and task carry state within an
episode. Episode k's records (every recorded array and the outcome) must not depend on the
episodes flown before it on the same env, with the collection's seeding (the seed alone) and the
evaluation's (a world seed option), for the expert and for the baselines, including after a
placement failure.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

import causalnav  # noqa: F401  (headless rendering before mujoco loads)
from causalnav.data.collect import CollectConfig, collect
from causalnav.data.manifest import episode_seed
from causalnav.data.reader import open_dataset
from causalnav.data.record import EpisodeRecorder, fly_expert_episode
from causalnav.errors import ConfigError
from causalnav.evaluation.config import trial_seeds
from causalnav.expert import ExpertConfig, ExpertPilot
from causalnav.pilots import ForwardPilot, StraightPilot
from causalnav.sim import make_env
from causalnav.sim.registry import close_cached_env
from causalnav.tasks.engine import fly_attempts, fly_episode, placed

SIZE = 32
FOREST = "causalnav/Forest-v1"


def _records(env: Any, pilot: Any, seed: int, options: dict[str, Any] | None = None) -> dict[str, Any]:
    flight = fly_episode(env, pilot, seed, options=options, observers=[EpisodeRecorder()])
    (recorder,) = flight.observers
    arrays = recorder.arrays() if flight.outcome.steps else {}
    return {"outcome": flight.outcome.to_dict(), "placed": flight.placed, "arrays": arrays}


def _assert_same(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a["outcome"] == b["outcome"] and a["placed"] == b["placed"]
    assert sorted(a["arrays"]) == sorted(b["arrays"])
    for name, x in a["arrays"].items():
        y = b["arrays"][name]
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name


@pytest.mark.parametrize(("task", "pilot", "seeds", "world"), [
    ("static", lambda: StraightPilot(), [3, 2], False),
    pytest.param("static", lambda: ExpertPilot(ExpertConfig()), [3, 2], False, marks=pytest.mark.slow),
    pytest.param("occlusion", lambda: StraightPilot(), [0, 7, 1], True, marks=pytest.mark.slow),
    pytest.param("hiking", lambda: ForwardPilot("free", 2.0), [4, 5, 6], True, marks=pytest.mark.slow),
])
def test_episode_k_is_the_same_after_other_episodes_on_the_same_env(
        task: str, pilot: Any, seeds: list[int], world: bool) -> None:
    def options(seed: int) -> dict[str, Any] | None:
        return {"world_seed": 2**31 + seed} if world else None

    reused = make_env("forest", task=task, image_size=SIZE, max_steps=120)
    fresh = make_env("forest", task=task, image_size=SIZE, max_steps=120)
    try:
        flown = [_records(reused, pilot(), s, options(s)) for s in seeds]
        assert any(f["outcome"]["steps"] > 10 for f in flown)  # the episodes before really flew
        alone = _records(fresh, pilot(), seeds[-1], options(seeds[-1]))
        _assert_same(flown[-1], alone)
        # and the same once more after it, on the reused env (nothing left from episode k itself)
        _assert_same(_records(reused, pilot(), seeds[-1], options(seeds[-1])), alone)
    finally:
        reused.close()
        fresh.close()


@pytest.mark.slow
def test_a_collected_slot_is_the_episode_a_fresh_env_records(tmp_path: Any) -> None:
    """``collect`` flies every slot on one env (one worker); the last slot's episode equals the
    expert flown alone in a fresh env with that slot's kept seed."""
    close_cached_env()
    config = CollectConfig(task="static", world="forest", episodes=3, seed=0, image_size=SIZE,
                           out=tmp_path / "ds", max_attempts=5,
                           progress=False)
    collect(config)
    close_cached_env()
    dataset = open_dataset(config.out, verify="full")
    entry = dataset.entry(2)
    fresh = fly_expert_episode(FOREST, "static", episode_seed(0, 2, entry.attempt), image_size=SIZE,
                               expert=config.resolved_expert())
    assert fresh.episode is not None
    for name, x in fresh.episode.arrays.items():
        assert np.array_equal(x, dataset.read(2, name), equal_nan=True), name
    stored = dataset.attrs(2)
    for key, value in fresh.episode.attrs.items():
        if key != "code_version":
            assert json.loads(json.dumps(value)) == stored[key], key


def test_fly_attempts_keeps_the_first_accepted_and_reports_every_attempt() -> None:
    flown = fly_attempts(lambda j: j * 10, keep=lambda r: r >= 20, max_attempts=5)
    assert (flown.tried, flown.kept, flown.attempt) == ((0, 10, 20), 20, 2)
    none = fly_attempts(lambda j: j, keep=lambda r: False, max_attempts=3)
    assert (none.tried, none.kept, none.attempt) == ((0, 1, 2), None, None)
    with pytest.raises(ConfigError, match="max_attempts"):
        fly_attempts(lambda j: j, keep=lambda r: True, max_attempts=0)


def test_a_placement_failure_is_not_a_flight_and_the_next_attempt_flies() -> None:
    env = make_env("forest", task="occlusion", image_size=SIZE, max_steps=20)
    try:
        def attempt(j: int) -> Any:
            episode_seed, world_seed = trial_seeds(0, 0, j)
            return fly_episode(env, StraightPilot(), episode_seed, options={"world_seed": world_seed})

        flown = fly_attempts(attempt, keep=placed, max_attempts=20)
        assert flown.kept is not None and flown.kept.placed and flown.kept.outcome.steps > 0
        for failed in flown.tried[:-1]:  # every earlier attempt: no valid scenario, nothing flown
            assert not failed.placed and failed.outcome.steps == 0
            assert failed.outcome.reason == env.unwrapped.task.failure or failed.outcome.reason.startswith("no-")
    finally:
        env.close()
