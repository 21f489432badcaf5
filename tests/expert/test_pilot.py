"""The expert flies each task's seeded episodes on the real simulator (32 px images)."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.data.record import FlightResult, fly_expert_episode
from causalnav.data.schema import ARRAY_NAMES, Episode
from causalnav.errors import ConfigError
from causalnav.expert import ExpertConfig
from causalnav.tasks import HikingConfig, HikingTask

FOREST = "causalnav/Forest-v0"
SIZE = 32


@pytest.fixture(scope="module")
def static_run() -> FlightResult:
    return fly_expert_episode(FOREST, "static", 1, image_size=SIZE)


def check_episode(ep: Episode, task: str) -> None:
    ep.validate()
    assert set(ep.arrays) == set(ARRAY_NAMES)
    assert ep.attrs["task"] == task and ep.attrs["env_id"] == FOREST
    assert ep.attrs["image_size"] == SIZE and ep["image"].shape[1:] == (SIZE, SIZE, 3)
    assert not ep["collision"].any()
    speed = np.linalg.norm(ep["command"][:, :3], axis=1)
    assert speed.max() <= ExpertConfig().speed + 1e-5
    assert ep["image"].std() > 5  # real frames, not blank
    # the records are a trajectory at 20 Hz: consecutive positions within max speed * 50 ms
    step = np.linalg.norm(np.diff(ep["position"], axis=0), axis=1)
    assert step.max() < 0.05 * 5.0 + 1e-6


def test_static_expert_reaches_target(static_run: FlightResult) -> None:
    assert static_run.reason == "ok", static_run
    ep = static_run.episode
    check_episode(ep, "static")
    target = ep["target"][0]
    assert np.all(ep["target"] == target)  # a static target
    np.testing.assert_allclose(ep["markers"][0, 0], target)
    # ended within ~1.5 m of it: the last record is one step before success
    assert np.linalg.norm(ep["position"][-1] - target) < 1.5 + 0.15
    # yaw faces the target while recording: commanded yaw = bearing to the target
    d = target[:2] - ep["position"][:, :2]
    far = np.linalg.norm(d, axis=1) > 1.0
    bearing = np.arctan2(d[:, 1], d[:, 0])
    err = np.angle(np.exp(1j * (ep["command"][:, 3] - bearing)))
    assert np.abs(err[far]).max() < 1e-4
    assert ep.attrs["pilot_config"]["speed"] == ExpertConfig().speed
    assert ep.attrs["world_seed"] == ep.attrs["world"]["seed"]


def test_expert_is_deterministic(static_run: FlightResult) -> None:
    again = fly_expert_episode(FOREST, "static", 1, image_size=SIZE)
    assert again.reason == static_run.reason and again.steps == static_run.steps
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(again.episode[name], static_run.episode[name], err_msg=name)
    assert again.episode.attrs == static_run.episode.attrs


@pytest.mark.slow
def test_chase_expert_follows_the_cube() -> None:
    res = fly_expert_episode(FOREST, "chase", 0, image_size=SIZE)
    assert res.reason == "ok", res
    ep = res.episode
    check_episode(ep, "chase")
    cube = ep["target"]
    assert np.linalg.norm(cube[-1] - cube[0]) > 10.0  # the cube moved along the path
    gap = np.linalg.norm(cube - ep["position"], axis=1)
    assert np.median(gap) < 4.5  # the drone keeps up with it (look-ahead 3 m)
    np.testing.assert_allclose(ep["markers"][:, 0], cube)


@pytest.mark.slow
def test_occlusion_expert_completes() -> None:
    res = fly_expert_episode(FOREST, "occlusion", 0, image_size=SIZE)
    assert res.reason == "ok", res
    check_episode(res.episode, "occlusion")


@pytest.mark.slow
def test_hiking_expert_visits_markers_in_turn() -> None:
    task = HikingTask(HikingConfig(n_markers=2))
    res = fly_expert_episode(FOREST, task, 0, image_size=SIZE)
    assert res.reason == "ok", res
    ep = res.episode
    check_episode(ep, "hiking")
    phase = ep["phase"]
    assert phase[0] == 0 and phase[-1] == 1 and np.all(np.diff(phase) >= 0)
    blazes = ep["markers"][0, 1:3]
    for k in range(2):  # each blaze reached (within 3 m) during its phase or right after
        rows = np.flatnonzero(phase == k)
        reach = np.linalg.norm(ep["position"][rows[-1]] - blazes[k])
        assert reach < 3.0 + 0.15
    np.testing.assert_allclose(ep["target"][phase == 1][0], blazes[1])
    assert task.phase == 0  # the caller's task object is copied, not mutated


@pytest.mark.slow
def test_static_expert_in_the_neighborhood_under_fog() -> None:
    res = fly_expert_episode("causalnav/Neighborhood-v0", "static", 1000, image_size=SIZE,
                             weather="Fog-v0")
    assert res.reason == "ok", res
    ep = res.episode
    assert ep.attrs["weather"] == "Fog-v0" and ep.attrs["world"]["kind"] == "neighborhood"
    assert not ep["collision"].any()
    assert np.linalg.norm(ep["position"][-1] - ep["target"][-1]) < 1.5 + 0.15


def test_unknown_task_and_bad_config() -> None:
    with pytest.raises(ConfigError, match="unknown task"):
        fly_expert_episode(FOREST, "nope", 0, image_size=SIZE)
    with pytest.raises(ConfigError, match="causalnav/Forest-v0"):
        fly_expert_episode("causalnav/Moon-v0", "static", 0, image_size=SIZE)
    with pytest.raises(ConfigError, match="speed"):
        ExpertConfig(speed=-1.0)
    with pytest.raises(ConfigError, match="replan_every"):
        ExpertConfig(replan_every=0)


def test_expert_config_dict_round_trip() -> None:
    cfg = ExpertConfig(speed=3.0, replan_every=5)
    assert ExpertConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="unknown ExpertConfig"):
        ExpertConfig.from_dict({"sped": 1.0})


class _NoGroundTruth:
    """Stands in for ``env.world`` while the pilot acts: any use of the world raises."""

    def __getattr__(self, name: str) -> None:
        raise AssertionError(f"the pilot read the world's ground truth ({name})")


class _Guarded:
    """The expert, with the world's ground truth taken away during each of its calls."""

    name = "expert"

    def __init__(self) -> None:
        from causalnav.expert import ExpertPilot

        self.pilot = ExpertPilot()
        self.calls = 0

    def _guard(self, env: object, fn: object, *args: object) -> object:
        world = env.world  # type: ignore[attr-defined]
        env.world = _NoGroundTruth()  # type: ignore[attr-defined]
        try:
            self.calls += 1
            return fn(*args)  # type: ignore[operator]
        finally:
            env.world = world  # type: ignore[attr-defined]

    def reset(self, env: object, obs: object, info: object) -> None:
        self.env = env
        self._guard(env, self.pilot.reset, env, obs, info)

    def act(self, obs: object, info: object) -> object:
        return self._guard(self.env, self.pilot.act, obs, info)


@pytest.mark.parametrize("task", ["static", pytest.param("chase", marks=pytest.mark.slow)])
def test_expert_flies_without_the_worlds_ground_truth(task: str) -> None:
    """The world object (occupancy, free-space sampling, obstacle arrays) raises whenever the
    expert is called; the flight still succeeds, so it plans on its lidar map alone."""
    import gymnasium as gym

    from causalnav.tasks import rollout

    env = gym.make(FOREST, image_size=SIZE, task=task, max_episode_steps=1200)
    try:
        pilot = _Guarded()
        outcome = rollout(env, pilot, seed=1 if task == "static" else 0)
    finally:
        env.close()
    assert outcome.reason == "ok", outcome
    assert pilot.calls == outcome.steps + 1  # reset + one act per step, all guarded
    assert outcome.min_clearance is not None and outcome.min_clearance > 0.15  # never touched
