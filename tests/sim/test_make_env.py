"""``causalnav.sim.make_env``: the one way causalnav builds an env, and the per-process cache."""

from __future__ import annotations

import numpy as np
import pytest

import causalnav  # noqa: F401  (headless rendering before mujoco loads)
from causalnav.errors import ConfigError
from causalnav.sim import CONTROL_RATE_HZ, env_id_for, make_env
from causalnav.sim.registry import MAX_EPISODE_STEPS, cached_env, close_cached_env


def test_a_world_name_and_its_env_id_build_the_same_env() -> None:
    assert env_id_for("forest") == env_id_for("causalnav/Forest-v1") == "causalnav/Forest-v1"
    assert env_id_for("causalnav/Forest-v0") == "causalnav/Forest-v0"
    assert env_id_for("airsim") == "causalnav/AirSim-v0"
    by_name = make_env("forest", task="static", weather="fog", intensity=0.5, image_size=32, max_steps=7)
    by_id = make_env("causalnav/Forest-v1", task="static", weather="Fog-v0", intensity=0.5, image_size=32,
                     max_steps=7)
    try:
        a, b = by_name.reset(seed=3)[0], by_id.reset(seed=3)[0]
        assert a["image"].shape == (32, 32, 3) and np.array_equal(a["image"], b["image"])
        assert by_name.unwrapped.task.name == "static" and by_name.spec.max_episode_steps == 7
        steps = 0
        truncated = False
        while not truncated:
            *_, truncated, _ = by_name.step(np.zeros(4, dtype=np.float32))
            steps += 1
        assert steps == 7
    finally:
        by_name.close()
        by_id.close()


def test_unknown_worlds_name_the_known_ones_and_the_default_limit_is_30_s() -> None:
    with pytest.raises(ConfigError, match=r"unknown world 'moon'.*forest.*causalnav/Forest-v0"):
        make_env("moon")
    assert MAX_EPISODE_STEPS == 30 * CONTROL_RATE_HZ
    env = make_env("neighborhood", image_size=32)
    try:
        assert env.spec.max_episode_steps == MAX_EPISODE_STEPS and env.unwrapped.task is None
    finally:
        env.close()


def test_cached_env_keeps_the_last_envs_and_shares_their_worlds() -> None:
    """The same arguments give the same env; other arguments a second env kept beside it, on a
    copy of the same compiled world (changing one model leaves the other alone); past
    ``CACHED_ENVS`` the least recently used env is closed."""
    from causalnav.sim.registry import CACHED_ENVS

    close_cached_env()
    try:
        a = cached_env("forest", task="static", image_size=32, max_steps=20)
        assert cached_env("causalnav/Forest-v1", task="static", image_size=32, max_steps=20) is a
        a.reset(seed=0, options={"world_seed": 4})
        assert a.unwrapped.model is not None
        b = cached_env("forest", task="hiking", image_size=64, max_steps=20)
        assert b is not a and b.unwrapped.task.name == "hiking"
        b.reset(seed=0, options={"world_seed": 4})
        assert a.unwrapped.model is not None  # still open
        assert b.unwrapped.world is a.unwrapped.world  # built once
        assert b.unwrapped.model is not a.unwrapped.model
        np.testing.assert_array_equal(b.unwrapped.model.geom_size, a.unwrapped.model.geom_size)
        before = a.unwrapped.model.geom_size[0].copy()
        b.unwrapped.model.geom_size[0] += 1.0
        np.testing.assert_array_equal(a.unwrapped.model.geom_size[0], before)
        others = [cached_env("forest", task="static", image_size=32, max_steps=21 + k) for k in range(CACHED_ENVS - 1)]
        assert a.unwrapped.model is None  # the least recently used was closed
        assert b.unwrapped.model is not None and all(o.unwrapped is not None for o in others)
        with pytest.raises(ConfigError, match="task name"):
            cached_env("forest", task=b.unwrapped.task)  # type: ignore[arg-type]
    finally:
        close_cached_env()


def test_an_env_without_camera_flies_the_same_and_renders_on_demand() -> None:
    """``camera=False``: the same states, rewards and infos step for step, observation frames all
    zeros; ``render_frame`` still renders the same frame as the env with the camera on."""
    from causalnav.sim.registry import renders_on_demand

    assert renders_on_demand("forest") and renders_on_demand("causalnav/Neighborhood-v0")
    assert not renders_on_demand("airsim")
    envs = [make_env("forest", task="static", image_size=32, max_steps=40, camera=c) for c in (True, False)]
    try:
        (seen, _), (blind, _) = (e.reset(seed=5) for e in envs)
        assert seen["image"].any() and not blind["image"].any() and not blind["depth"].any()
        for k in range(40):
            action = np.array([1.5, 0.2 * np.sin(k), 0.1, 0.05 * k], np.float32)
            (a, ra, ta, ua, ia), (b, rb, tb, ub, ib) = (e.step(action) for e in envs)
            np.testing.assert_array_equal(a["state"], b["state"])
            assert (ra, ta, ua) == (rb, tb, ub) and ia.keys() == ib.keys()
            assert not b["image"].any()
            if ta or ua:
                break
        fa, fb = (e.unwrapped.render_frame() for e in envs)
        np.testing.assert_array_equal(fa.rgb, fb.rgb)
        assert fa.rgb.any()
    finally:
        for e in envs:
            e.close()
