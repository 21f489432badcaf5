"""The flight settings a dataset was recorded with (``data.flight.recorded_flight``), read from
datasets on disk: new ones (``pilot_config``), ones written before the rename (``expert``), and
ones that store none."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from causalnav.data.flight import DEFAULT_YAW_RULE, RecordedFlight, recorded_flight
from causalnav.data.reader import open_dataset
from causalnav.data.schema import LEGACY_ATTRS, PILOT_CONFIG, PILOT_STATS, pilot_config, pilot_stats
from causalnav.data.store import DatasetWriter
from causalnav.data.synthetic import make_synthetic_episode
from causalnav.tasks.commands import DEFAULT_YAW_RATE

SETTINGS = {"speed": 2.5, "yaw": "velocity", "yaw_rate": 0.7}


def _dataset(root: Path, attrs: dict[str, Any], config: dict[str, Any] | None = None) -> Path:
    writer = DatasetWriter(root, {"task": "static", "world": "synthetic", **(config or {})},
                           requested_episodes=1, val_fraction=0.0, split_seed=0, test_fraction=0.0)
    episode = make_synthetic_episode(length=30, image_size=16, seed=3)
    episode.attrs.update(attrs)
    writer.write(0, episode.validate(), seed=3, attempt=0)
    return root


@pytest.mark.parametrize("key", [PILOT_CONFIG, LEGACY_ATTRS[PILOT_CONFIG]])
def test_the_pilot_settings_are_read_under_the_new_and_the_old_attribute(tmp_path: Path, key: str) -> None:
    ds = open_dataset(_dataset(tmp_path / key, {key: SETTINGS}))
    assert recorded_flight(ds) == RecordedFlight(speed=2.5, yaw="velocity", yaw_rate=0.7)
    assert pilot_config(ds.attrs(0)) == SETTINGS


def test_the_collection_config_comes_before_the_episode_attributes(tmp_path: Path) -> None:
    ds = open_dataset(_dataset(tmp_path / "d", {PILOT_CONFIG: SETTINGS}, {"expert": {"speed": 4.0}}))
    assert recorded_flight(ds) == RecordedFlight(speed=4.0, yaw=DEFAULT_YAW_RULE,
                                                 yaw_rate=DEFAULT_YAW_RATE)


def test_without_settings_the_speed_is_the_median_commanded_speed(tmp_path: Path) -> None:
    ds = open_dataset(_dataset(tmp_path / "d", {}))
    command = ds.read(0, "command")
    moving = np.linalg.norm(command[:, :3], axis=1)
    flight = recorded_flight(ds)
    assert flight.speed == pytest.approx(float(np.median(moving[moving > 1e-3])))
    assert flight.speed > 0.5
    assert (flight.yaw, flight.yaw_rate) == ("target", DEFAULT_YAW_RATE)


def test_pilot_stats_accept_the_old_attribute() -> None:
    assert pilot_stats({PILOT_STATS: {"replans": 2}}) == {"replans": 2}
    assert pilot_stats({"expert_stats": {"replans": 3}}) == {"replans": 3}
    assert pilot_stats({}) == {} and pilot_config({}) == {}
