"""Fixtures of the training tests: small learnable datasets written through the real dataset
writer, and a small training config.

The drone flies forward at 2 m/s with a sinusoidal sideways velocity and a fixed heading; each
image shows a bright blob whose column encodes the sideways velocity of that record, so the
direction label can be read off the image and training has something to learn.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from causalnav.data.schema import Episode
from causalnav.data.store import DatasetWriter
from causalnav.sim.registry import CONTROL_RATE_HZ
from causalnav.training import TrainConfig


def blob_episode(length: int, image_size: int, seed: int) -> Episode:
    """One episode of ``length`` records whose images predict the next displacement."""
    rng = np.random.default_rng([seed, 11])
    dt = 1.0 / CONTROL_RATE_HZ
    t = np.arange(length) * dt
    period, phase = rng.uniform(1.5, 3.0), rng.uniform(0, 2 * np.pi)
    vy = 2.0 * np.sin(2 * np.pi * t / period + phase)
    velocity = np.stack([np.full(length, 2.0), vy, np.zeros(length)], axis=1)
    position = np.zeros((length, 3))
    position[0] = (rng.uniform(-5, 5), rng.uniform(-5, 5), 2.0)
    position[1:] = position[0] + np.cumsum(velocity[:-1] * dt, axis=0)
    quaternion = np.tile([1.0, 0.0, 0.0, 0.0], (length, 1))
    images = rng.integers(0, 40, size=(length, image_size, image_size, 3), dtype=np.uint8)
    half = max(2, image_size // 8)
    for i in range(length):
        # y points left in the heading frame: positive vy -> blob on the left of the image
        col = round(float(0.5 - 0.35 * vy[i] / 2.0) * (image_size - 1))
        row = image_size // 2
        images[i, row - half:row + half, max(0, col - half):col + half] = 255
    target = np.tile(position[-1], (length, 1))
    return Episode(
        arrays={
            "image": images, "position": position, "quaternion": quaternion,
            "velocity": velocity,
            "command": np.concatenate([velocity, np.zeros((length, 1))], axis=1).astype(np.float32),
            "target": target, "markers": target[:, None, :].copy(),
            "phase": np.zeros(length, dtype=np.int16), "collision": np.zeros(length, dtype=bool),
            "qpos": np.concatenate([position, quaternion], axis=1),
            "qvel": np.concatenate([velocity, np.zeros((length, 3))], axis=1),
            "mocap_pos": target[:, None, :].copy(),
        },
        attrs={
            "env_id": "causalnav/Forest-v0", "task": "static", "weather": "Clear-v0",
            "episode_seed": int(seed), "world_seed": int(seed), "image_size": int(image_size),
            "control_rate_hz": float(CONTROL_RATE_HZ),
        },
    )


def write_blob_dataset(path: Path, *, episodes: int = 4, length: int = 80, image_size: int = 32,
                       world: str = "forest", task: str = "static", seed: int = 0,
                       val_fraction: float = 0.25, test_fraction: float = 0.0) -> Path:
    """Write a dataset folder of :func:`blob_episode` episodes; return its path."""
    config = {"task": task, "world": world, "weather": "Clear-v0", "image_size": image_size,
              "seed": seed}
    writer = DatasetWriter(path, config, requested_episodes=episodes, val_fraction=val_fraction,
                           split_seed=seed, test_fraction=test_fraction)
    for slot in range(episodes):
        ep_seed = int(np.random.SeedSequence([seed, slot]).generate_state(1)[0])
        writer.write(slot, blob_episode(length, image_size, ep_seed), seed=ep_seed, attempt=0)
    return Path(path)


@pytest.fixture(scope="session")
def make_dataset() -> Callable[..., Path]:
    """``make_dataset(path, episodes=4, length=80, image_size=32, world=..., task=...,
    val_fraction=0.25, test_fraction=0.0)``."""
    return write_blob_dataset


@pytest.fixture(scope="session")
def blob_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 episodes (3 train, 1 val) of 80 records at 32x32 px, static task in a forest."""
    return write_blob_dataset(tmp_path_factory.mktemp("data") / "static-forest")


@pytest.fixture
def small_config(blob_dataset: Path, tmp_path: Path) -> Callable[..., TrainConfig]:
    """``small_config(**changes)``: an LSTM on 16-step windows, 4 batches of 4 per epoch."""

    def make(**changes: Any) -> TrainConfig:
        base: dict[str, Any] = dict(
            model="lstm", data=str(blob_dataset), seed=0, epochs=2, window=16, stride=4,
            batch_size=4, limit_train_batches=4, out=str(tmp_path / "runs"),
            progress_bar=False, in_memory=True,
        )
        base.update(changes)
        return TrainConfig(**base)

    return make
