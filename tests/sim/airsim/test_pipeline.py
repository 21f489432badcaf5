"""The pipeline through `causalnav/AirSim-v0` on the stand-in: the expert's recorded flight agrees
with the MuJoCo env's for the same world and start, and ``collect`` fills a 2-episode dataset
(the same code path as ``causalnav collect --world airsim``)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from causalnav.data.collect import CollectConfig, collect
from causalnav.data.reader import open_dataset
from causalnav.data.record import EpisodeRecorder
from causalnav.data.windows import WindowDataset
from causalnav.expert import ExpertPilot
from causalnav.sim.airsim.client import ADDRESS_ENV
from causalnav.sim.env import CausalNavEnv
from causalnav.tasks import rollout

SIZE = 32


@pytest.mark.slow
def test_the_expert_flies_the_same_episode_on_both(aligned: Any) -> None:
    origin = aligned.origin
    mj = CausalNavEnv("forest", image_size=SIZE, world_kwargs=aligned.world_kwargs, task="static")
    air = gym.make("causalnav/AirSim-v0", image_size=SIZE, task="static", max_episode_steps=600, **aligned.kwargs)
    try:
        mj.reset(seed=0, options={"world_seed": aligned.world_seed})
        rng = np.random.default_rng(6)  # a start whose flight is short (~100 steps)
        while True:
            start = np.asarray(mj.world.sample_free_position(rng, z_range=(1.5, 3.0), clearance=1.5))
            if np.linalg.norm(start[:2] - origin[:2]) < 20.0:
                break
        opts_mj = {"world_seed": aligned.world_seed, "start": start, "yaw": 0.4}
        rec_mj, rec_air = EpisodeRecorder(), EpisodeRecorder()
        out_mj = rollout(mj, ExpertPilot(), seed=11, options=opts_mj, observers=[rec_mj], max_steps=400)
        out_air = rollout(air, ExpertPilot(), seed=11, options={"start": start - origin, "yaw": 0.4},
                          observers=[rec_air], max_steps=400)
    finally:
        air.close()
        mj.close()
    assert out_mj.reason == "ok" and out_mj.steps > 40, out_mj
    assert (out_air.reason, out_air.steps) == (out_mj.reason, out_mj.steps)
    assert out_air.min_clearance is None and out_mj.min_clearance is not None  # no ground truth there
    assert out_air.path_length == pytest.approx(out_mj.path_length, abs=1e-6)
    a, m = rec_air.arrays(), rec_mj.arrays()
    np.testing.assert_array_equal(a["image"], m["image"])  # every frame the expert saw, bit for bit
    np.testing.assert_allclose(a["position"] + origin, m["position"], atol=1e-6)
    np.testing.assert_allclose(a["command"], m["command"], atol=1e-5)
    np.testing.assert_allclose(a["target"] + origin, m["target"], atol=1e-9)
    np.testing.assert_allclose(a["qpos"][:, 3:], m["qpos"][:, 3:], atol=1e-6)
    assert a["mocap_pos"].shape == m["mocap_pos"].shape


@pytest.mark.slow
def test_collect_two_episodes_through_airsim(aligned: Any, tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ADDRESS_ENV, aligned.address)  # how `causalnav collect --world airsim` finds it
    out = collect(CollectConfig(task="static", world="airsim", episodes=2, seed=1, image_size=SIZE,
                                out=tmp_path / "airsim-static", val_fraction=0.5, progress=False,
                                max_attempts=4))
    ds = open_dataset(out, verify="full")
    assert ds.config["env_id"] == "causalnav/AirSim-v0" and ds.config["world"] == "airsim"
    assert [e.slot for e in ds.entries] == [0, 1]
    for entry in ds.entries:
        attrs = ds.attrs(entry.slot)
        assert attrs["world_seed"] is None and attrs["world"]["kind"] == "airsim"
        assert attrs["world"]["address"] == aligned.address and attrs["camera"]["fovy_deg"] == 90.0
        assert attrs["reason"] == "ok" and attrs["image_size"] == SIZE
        ep = ds.read_episode(entry.slot)
        assert ep["qpos"].shape[1] == 7 and ep["qvel"].shape[1] == 6 and not ep["collision"].any()
        assert ep["image"].std() > 5
    assert len(WindowDataset(out, "train", window=16, stride=8)) > 0  # training reads it as any dataset


@pytest.mark.slow
def test_evaluate_two_trials_through_airsim(aligned: Any, tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """`causalnav evaluate --world airsim`: one map, seeded starts, ground-truth metrics missing."""
    from causalnav.evaluation import EvalConfig, evaluate, read_records

    monkeypatch.setenv(ADDRESS_ENV, aligned.address)
    out = evaluate(EvalConfig(pilots=("expert", "straight"), world="airsim", trials=2, out=tmp_path,
                              progress=False))
    for pilot in ("expert", "straight"):
        records = read_records(out / pilot / "any" / "airsim" / "static-clear")  # protocol-free pilots
        assert sorted(records) == [0, 1]
        for r in records.values():
            assert r["world_seed"] is None and r["min_clearance"] is None  # no world, no ground truth
            assert r["steps"] > 0 and r["path_length"] > 0
    expert = read_records(out / "expert" / "any" / "airsim" / "static-clear")
    straight = read_records(out / "straight" / "any" / "airsim" / "static-clear")
    assert [r["episode_seed"] for r in expert.values()] == [r["episode_seed"] for r in straight.values()]
    assert sum(r["success"] for r in expert.values()) >= 1


def test_one_simulator_is_flown_by_one_worker() -> None:
    from causalnav.errors import ConfigError
    from causalnav.evaluation import EvalConfig

    with pytest.raises(ConfigError, match="one running simulator"):
        CollectConfig(task="static", world="airsim", workers=2)
    with pytest.raises(ConfigError, match="--workers 1"):
        EvalConfig(pilots=("expert",), world="airsim", workers=2)
