"""Small synthetic episodes and datasets, for tests and for code that needs a dataset folder
before a simulator is at hand (training, windows). They follow the schema exactly; the
trajectory is a smooth seeded curve and the images are seeded noise plus a moving red square.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.data.manifest import episode_seed
from causalnav.data.schema import Episode
from causalnav.data.store import DatasetWriter
from causalnav.geometry import world_to_heading
from causalnav.sim.contract import CONTROL_RATE_HZ

SYNTHETIC_ENV_ID = "causalnav/Synthetic-v0"


def make_synthetic_episode(
    length: int = 80, image_size: int = 32, seed: int = 0, *, markers: int = 1
) -> Episode:
    """A valid :class:`Episode` of ``length`` records with ``image_size`` square images.

    Position follows a seeded curve at ~2 m/s (world frame, metres); the yaw faces the direction
    of motion plus a seeded wobble; the quaternion is yaw-only (w, 0, 0, sin(yaw/2)); the expert
    label is the direction of the velocity in the heading frame (every record labelled, flown by
    the expert).
    """
    rng = np.random.default_rng([seed, 7])
    t = np.arange(length) / CONTROL_RATE_HZ
    phase = rng.uniform(0, 2 * np.pi, size=3)
    speed = rng.uniform(1.0, 3.0)
    position = np.stack(
        [
            speed * t + 0.5 * np.sin(0.7 * t + phase[0]),
            2.0 * np.sin(0.3 * t + phase[1]),
            2.0 + 0.3 * np.sin(0.5 * t + phase[2]),
        ],
        axis=1,
    )
    velocity = np.gradient(position, 1.0 / CONTROL_RATE_HZ, axis=0)
    yaw = np.arctan2(velocity[:, 1], velocity[:, 0]) + 0.2 * np.sin(t + phase[0])
    quaternion = np.stack(
        [np.cos(yaw / 2), np.zeros(length), np.zeros(length), np.sin(yaw / 2)], axis=1
    )
    command = np.concatenate([velocity, yaw[:, None]], axis=1).astype(np.float32)
    target = np.tile(position[-1] + np.array([1.0, 0.0, 0.0]), (length, 1))
    marker_pos = np.repeat(target[:, None, :], markers, axis=1)
    images = rng.integers(0, 60, size=(length, image_size, image_size, 3), dtype=np.uint8)
    side = max(1, image_size // 6)
    for i in range(length):
        c = int((i * 3) % max(1, image_size - side))
        images[i, c : c + side, c : c + side] = (220, 30, 30)
    local = world_to_heading(velocity, yaw)
    label = (local / np.linalg.norm(local, axis=1, keepdims=True)).astype(np.float32)
    qpos = np.concatenate([position, quaternion], axis=1)
    qvel = np.concatenate([velocity, np.zeros((length, 3))], axis=1)
    return Episode(
        arrays={
            "image": images,
            "position": position,
            "quaternion": quaternion,
            "velocity": velocity,
            "command": command,
            "target": target,
            "markers": marker_pos,
            "phase": np.zeros(length, dtype=np.int16),
            "collision": np.zeros(length, dtype=bool),
            "qpos": qpos,
            "qvel": qvel,
            "mocap_pos": target[:, None, :].copy(),
            "label": label,
            "flown_by": np.zeros(length, dtype=np.int8),
            "labelled": np.ones(length, dtype=bool),
        },
        attrs={
            "env_id": SYNTHETIC_ENV_ID,
            "task": "static",
            "weather": "Clear-v0",
            "weather_intensity": 1.0,
            "episode_seed": int(seed),
            "world_seed": int(seed),
            "image_size": int(image_size),
            "control_rate_hz": float(CONTROL_RATE_HZ),
            "camera": {"fovy_deg": 90.0, "pos": [0.1, 0.0, 0.0], "quat": [0.5, 0.5, -0.5, -0.5]},
        },
    )


def write_synthetic_dataset(
    path: str | os.PathLike[str],
    episodes: int = 3,
    length: int = 80,
    image_size: int = 32,
    seed: int = 0,
    val_fraction: float = 0.34,
) -> Path:
    """Write ``episodes`` synthetic episodes of ``length`` records into a new dataset folder."""
    config = {"task": "static", "world": "synthetic", "weather": "Clear-v0",
              "image_size": image_size, "seed": seed, "length": length}
    writer = DatasetWriter(path, config, requested_episodes=episodes,
                           val_fraction=val_fraction, split_seed=seed)
    for slot in range(episodes):
        if slot in writer.finished_slots:
            continue
        ep_seed = episode_seed(seed, slot, 0)
        writer.write(slot, make_synthetic_episode(length, image_size, ep_seed), seed=ep_seed, attempt=0)
    return Path(path)


@dataclass(frozen=True)
class SyntheticResult:
    """Same fields as ``causalnav.data.record.FlightResult``."""

    episode: Episode | None
    reason: str


def fly_synthetic_episode(
    env_id: str, task: str, seed: int, *, weather: str = "Clear-v0", image_size: int = 32,
    expert: Any = None,
) -> SyntheticResult:
    """A stand-in pilot with ``fly_expert_episode``'s signature (``CollectConfig.flight_fn``), for
    exercising collection bookkeeping without a simulator: deterministic in its arguments; one
    seed in four "collides" (no episode); kept episodes have 66..95 records."""
    if seed % 4 == 0:
        return SyntheticResult(None, "collision")
    ep = make_synthetic_episode(length=66 + seed % 30, image_size=image_size, seed=seed)
    ep.attrs.update(env_id=env_id, task=task, weather=weather, episode_seed=int(seed))
    return SyntheticResult(ep, "ok")
