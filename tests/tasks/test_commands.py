"""Heading-frame directions back to env actions: the inverse of the training labels."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import causalnav  # noqa: F401  (env ids, headless GL)
from causalnav.data.labels import direction_labels
from causalnav.data.record import fly_expert_episode
from causalnav.errors import ConfigError
from causalnav.tasks.commands import direction_to_action, follow_velocity


def test_actions_integrated_give_back_their_labels() -> None:
    """Labels of the path that the actions command (kinematics, no simulator) are the directions."""
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    yaw = rng.uniform(-math.pi, math.pi, size=40)
    pos = np.zeros((41, 3))
    for i in range(40):
        action = direction_to_action(directions[i], yaw=yaw[i], speed=2.0, rule="velocity")
        assert np.linalg.norm(action[:3]) == pytest.approx(2.0, rel=1e-6)
        pos[i + 1] = pos[i] + action[:3].astype(np.float64) * 0.05
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    quat = np.concatenate([quat, quat[-1:]])
    labels = direction_labels(pos, quat)
    np.testing.assert_allclose(labels, directions, atol=1e-6)


def test_yaw_rules() -> None:
    # target: face the marker
    a = direction_to_action([1, 0, 0], yaw=0.0, speed=1.0, rule="target",
                            position=[0, 0, 2], marker=[0, 5, 2])
    assert a[3] == pytest.approx(math.pi / 2)
    # velocity: turn toward the motion, at most yaw_rate * dt per step
    a = direction_to_action([0, 1, 0], yaw=0.0, speed=2.0, rule="velocity", dt=0.05, yaw_rate=1.0)
    assert a[3] == pytest.approx(0.05)
    assert follow_velocity(0.0, [0.1, 0.1, 0.0], 0.05) == 0.0  # too slow to turn
    assert follow_velocity(3.1, [-1.0, -0.01, 0.0], 0.05, max_rate=10.0) == pytest.approx(
        math.atan2(-0.01, -1.0) , abs=1e-9)  # across the +-pi seam, the short way
    np.testing.assert_array_equal(direction_to_action([0, 0, 0], yaw=1.0, speed=2.0)[:3], 0.0)
    with pytest.raises(ConfigError, match="target, velocity"):
        direction_to_action([1, 0, 0], yaw=0.0, speed=1.0, rule="sideways")


@pytest.mark.slow
def test_recorded_labels_flown_as_actions_reproduce_the_flight() -> None:
    """An expert episode's labels, turned into actions and flown from the same start, retrace
    its displacement directions (the drone's own lag is the only difference)."""
    res = fly_expert_episode("causalnav/Forest-v0", "static", 1, image_size=32)
    assert res.episode is not None
    pos, quat = res.episode["position"], res.episode["quaternion"]
    labels = direction_labels(pos, quat)
    speeds = np.linalg.norm(np.diff(pos, axis=0), axis=1) * 20.0
    env = gym.make("causalnav/Forest-v0", image_size=32, task="static")
    try:
        _, info = env.reset(seed=1)
        np.testing.assert_allclose(info["position"], pos[0])
        flown = [info["position"]]
        for label, speed in zip(labels, speeds, strict=True):
            action = direction_to_action(label, yaw=info["yaw"], speed=speed,
                                         position=info["position"], marker=info["marker"])
            _, _, terminated, truncated, info = env.step(action)
            flown.append(info["position"])
            assert not info["collision"]
            if terminated or truncated:
                break
    finally:
        env.close()
    got = np.diff(np.asarray(flown), axis=0)
    want = np.diff(pos, axis=0)[: len(got)]
    moving = np.linalg.norm(want, axis=1) > 1e-3
    cos = np.sum(got[moving] * want[moving], axis=1) / (
        np.linalg.norm(got[moving], axis=1) * np.linalg.norm(want[moving], axis=1))
    assert len(got) >= len(labels) - 1
    assert cos.mean() > 0.98 and np.percentile(cos, 5) > 0.9
    assert np.linalg.norm(flown[-1] - pos[len(got)]) < 1.0
