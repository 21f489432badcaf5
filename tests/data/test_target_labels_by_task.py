"""``--label target`` on a real small collection of every task: the label is the direction to
what a seeing pilot should fly to (the task's ``face``) at every record, in the heading frame.

The truth is read from the recorded marker positions, not from the ``target`` array the label
is computed from: static's cube, chase's cube (it rides the look-ahead point), hiking's blaze of
the record's phase, occlusion's cube (also while it is hidden, where the marker reads NaN).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from causalnav.data.collect import CollectConfig, collect
from causalnav.data.labels import target_labels
from causalnav.data.reader import open_dataset
from causalnav.data.windows import WindowDataset
from causalnav.errors import DataError
from causalnav.tasks.hiking import FIRST_BLAZE

TASKS = ("static", "chase", "hiking", "occlusion")
pytestmark = pytest.mark.slow  # one real expert episode per task (about 90 s in all)


@pytest.fixture(scope="module")
def collections(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One noisy expert episode per task at 32 px with the 1 m cube (the table4 recipe's data)."""
    root = tmp_path_factory.mktemp("labels")
    out = {}
    for task in TASKS:
        out[task] = root / task
        collect(CollectConfig(task=task, world="forest", episodes=1, seed=3, image_size=32, out=out[task],
                              progress=False, noise=0.5, start_yaw_offset=15.0, target_size=1.0,
                              expert={"yaw": "velocity"}))
    return out


def _heading(d: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """World vectors ``(T, 3)`` in the heading frame of each record (x forward, y left, z up), unit."""
    w, x, y, z = quaternion.T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    local = np.stack([d[:, 0] * np.cos(yaw) + d[:, 1] * np.sin(yaw),
                      -d[:, 0] * np.sin(yaw) + d[:, 1] * np.cos(yaw), d[:, 2]], axis=1)
    return local / np.linalg.norm(local, axis=1, keepdims=True)


def _face_from_markers(task: str, markers: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """What the pilot should fly to at each record ``(T, 3)``, from the recorded markers only."""
    if task == "hiking":
        return markers[np.arange(len(phase)), FIRST_BLAZE + phase.astype(int)]
    cube = markers[:, 0]
    if task == "occlusion":  # hidden for a while: the cube did not move (a static target)
        seen = np.isfinite(cube).all(axis=1)
        assert seen.any()
        assert np.allclose(cube[seen], cube[seen][0])
        return np.repeat(cube[seen][:1], len(cube), axis=0)
    return cube


@pytest.mark.parametrize("task", TASKS)
def test_the_target_label_is_the_direction_to_the_tasks_face_at_every_record(collections: dict[str, Path],
                                                                              task: str) -> None:
    ds = open_dataset(collections[task])
    (entry,) = ds.entries
    slot = entry.slot
    position, quaternion = ds.read(slot, "position"), ds.read(slot, "quaternion")
    face = _face_from_markers(task, ds.read(slot, "markers"), ds.read(slot, "phase"))
    expected = _heading(face - position, quaternion)
    windows = WindowDataset(collections[task], "all", window=8, stride=8, label="target")
    labels = windows.labels(slot)
    assert labels.shape == (entry.length, 3) and np.isfinite(labels).all()  # no NaN label to train on
    np.testing.assert_allclose(labels, expected, atol=1e-5)
    if task == "chase":  # the cube rides the path ahead of the drone: it moves with the flight
        cube = ds.read(slot, "markers")[:, 0]
        assert np.linalg.norm(cube[-1] - cube[0]) > 5.0
        ahead = np.linalg.norm(cube - position, axis=1)
        assert np.median(ahead) > 1.0 and np.median(ahead) < 6.0  # about the 3 m look-ahead
    if task == "hiking":  # the label follows the blazes in turn
        phase = ds.read(slot, "phase")
        assert phase.max() >= 1, "the expert reached the first blaze; the label moved to the next"
    if task == "occlusion":
        cube = ds.read(slot, "markers")[:, 0]
        attrs = ds.attrs(slot)
        hidden = ~np.isfinite(cube).all(axis=1)
        # the cube is hidden behind an obstacle (start-hidden) or taken out of view for a while
        # (hidden-window, NaN marker rows): the label stays on it all the same
        assert attrs["task"] == "occlusion" and np.isfinite(labels[hidden]).all()


def test_a_task_with_no_target_to_label_is_an_error_naming_it(collections: dict[str, Path]) -> None:
    """No registered task records a record without a target (a failed placement records
    nothing); a dataset whose records lack one is refused, never trained on as NaN labels."""
    ds = open_dataset(collections["hiking"])
    slot = ds.entries[0].slot
    position, target, quaternion = (ds.read(slot, k) for k in ("position", "target", "quaternion"))
    assert np.isfinite(target).all()
    target = target.copy()
    target[5:9] = math.nan
    with pytest.raises(DataError, match=r"task 'hiking' has no target to label at 4 of \d+ records "
                                        r"\(episode 000000\).*--label expert"):
        target_labels(position, target, quaternion, task="hiking", where="episode 000000")
    with pytest.raises(DataError, match=r"task 'unknown' has no target"):
        target_labels(position, np.full_like(target, math.nan), quaternion)
