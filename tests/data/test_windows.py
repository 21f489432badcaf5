"""WindowDataset and labels: shapes, ranges, unit labels consistent with poses, splits, errors."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from causalnav.data.labels import direction_labels
from causalnav.data.reader import open_dataset
from causalnav.data.store import DatasetWriter
from causalnav.data.synthetic import make_synthetic_episode, write_synthetic_dataset
from causalnav.data.windows import WindowDataset
from causalnav.errors import ConfigError, DataError
from causalnav.models.inputs import frames_to_input


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("w") / "ds", episodes=4, length=90,
                                   image_size=16, val_fraction=0.25)


def test_items_have_the_documented_shapes_and_ranges(dataset: Path) -> None:
    ds = WindowDataset(dataset, "train", window=64, transform=frames_to_input)
    images, labels = ds[0]
    assert images.shape == (64, 3, 16, 16) and images.dtype == torch.float32
    assert labels.shape == (64, 3) and labels.dtype == torch.float32
    assert 0.0 <= float(images.min()) and float(images.max()) <= 1.0
    slot, start = ds.window_index(5)
    raw = open_dataset(dataset).read(slot, "image", start, start + 64)
    expected = torch.from_numpy(raw).permute(0, 3, 1, 2).float() / 255.0
    torch.testing.assert_close(ds[5][0], expected)
    # dense windows: 90 records give 90 - 64 = 26 windows per episode
    assert len(ds) == 26 * len(ds.episodes)
    # without a transform the window holds the stored uint8 frames (data does not import models)
    frames = WindowDataset(dataset, "train", window=64)[5][0]
    assert frames.dtype == torch.uint8 and np.array_equal(frames.numpy(), raw)


def test_labels_are_unit_vectors_consistent_with_stored_poses(dataset: Path) -> None:
    ds = WindowDataset(dataset, "train", window=64, stride=7)
    raw = open_dataset(dataset)
    for index in range(len(ds)):
        slot, start = ds.window_index(index)
        _, labels = ds[index]
        lab = labels.numpy().astype(np.float64)
        np.testing.assert_allclose(np.linalg.norm(lab, axis=1), 1.0, atol=1e-6)
        pos = raw.read(slot, "position", start, start + 65)
        quat = raw.read(slot, "quaternion", start, start + 64)
        disp = np.diff(pos, axis=0)
        # rebuild the world directions with MuJoCo's rotation, not with the code under test
        world = np.empty_like(lab)
        for i, q in enumerate(quat):
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, q)
            forward = mat.reshape(3, 3)[:, 0] * [1.0, 1.0, 0.0]
            forward /= np.linalg.norm(forward)
            left = np.cross([0.0, 0.0, 1.0], forward)
            world[i] = lab[i, 0] * forward + lab[i, 1] * left + [0.0, 0.0, lab[i, 2]]
        np.testing.assert_allclose(world, disp / np.linalg.norm(disp, axis=1, keepdims=True),
                                   atol=1e-5)


def test_heading_frame_is_x_forward_y_left_z_up() -> None:
    yaw = np.pi / 2  # facing world +y
    quat = np.array([[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]] * 4)
    pos = np.array([[0, 0, 0], [0, 1, 0], [-1, 1, 0], [-1, 1, 2]], dtype=float)
    labels = direction_labels(pos, quat)
    assert labels is not None
    np.testing.assert_allclose(labels, [[1, 0, 0], [0, 1, 0], [0, 0, 1]], atol=1e-6)


def test_zero_length_displacements_carry_the_previous_label() -> None:
    quat = np.tile([1.0, 0, 0, 0], (6, 1))
    pos = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 2, 0], [1, 2, 0]], float)
    labels = direction_labels(pos, quat)
    assert labels is not None
    np.testing.assert_allclose(labels, [[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]])
    assert direction_labels(np.zeros((5, 3)), np.tile([1.0, 0, 0, 0], (5, 1))) is None


def test_split_by_episode_is_disjoint_and_overridable(dataset: Path) -> None:
    train = WindowDataset(dataset, "train", window=64)
    val = WindowDataset(dataset, "val", window=64)
    assert set(train.episodes).isdisjoint(val.episodes)
    assert sorted(train.episodes + val.episodes) == [0, 1, 2, 3]
    assert len(val.episodes) == 1
    other = WindowDataset(dataset, "val", window=64, val_fraction=0.5, split_seed=9)
    assert len(other.episodes) == 2


def test_stride_and_in_memory(dataset: Path) -> None:
    dense = WindowDataset(dataset, "train", window=32)
    sparse = WindowDataset(dataset, "train", window=32, stride=32, in_memory=True)
    assert len(sparse) == 2 * len(sparse.episodes)  # starts 0 and 32 of 58 possible
    slot, start = sparse.window_index(1)
    match = [i for i in range(len(dense)) if dense.window_index(i) == (slot, start)]
    torch.testing.assert_close(dense[match[0]][0], sparse[1][0])
    torch.testing.assert_close(dense[match[0]][1], sparse[1][1])


def test_short_episodes_give_a_clear_error(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "short", episodes=2, length=40, image_size=16)
    with pytest.raises(DataError, match=r"no window of 65 records fits .* longest 40 records"):
        WindowDataset(root, "train", window=64)
    assert len(WindowDataset(root, "train", window=16)) > 0


def test_stationary_episode_is_left_out(tmp_path: Path) -> None:
    writer = DatasetWriter(tmp_path / "ds", {"w": 1}, requested_episodes=2, val_fraction=0.0)
    moving = make_synthetic_episode(length=20, image_size=8, seed=1)
    still = make_synthetic_episode(length=20, image_size=8, seed=2)
    still.arrays["position"] = np.zeros_like(still.arrays["position"])
    writer.write(0, moving, seed=1, attempt=0)
    writer.write(1, still, seed=2, attempt=0)
    ds = WindowDataset(tmp_path / "ds", "train", window=8)
    assert ds.episodes == [0]


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="split='holdout'"):  # "test" is a split now
        WindowDataset("unused", "holdout")
    with pytest.raises(ConfigError, match="window=0"):
        WindowDataset("unused", "train", window=0)
    with pytest.raises(ConfigError, match="stride=0"):
        WindowDataset("unused", "train", stride=0)


def test_dataloader_with_worker_processes(dataset: Path) -> None:
    ds = WindowDataset(dataset, "train", window=64, stride=4)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, num_workers=2, shuffle=False)
    batches = list(loader)
    assert sum(b[0].shape[0] for b in batches) == len(ds)
    torch.testing.assert_close(batches[0][0][1], ds[1][0])
