"""`causalnav explain` on real runs: the video, the Figure-1 layout and the maps, on a collected
dataset and on a closed-loop flight written by `evaluate --video`; bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from causalnav.analysis.explain import (
    FIGURE_DPI,
    ExplainConfig,
    chosen_frames,
    explain,
    figure_size,
)
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError, DataError
from causalnav.models import load_run


def video_frames(path: Path) -> tuple[int, tuple[int, int]]:
    import imageio.v2 as iio

    with iio.get_reader(path) as reader:
        return reader.count_frames(), tuple(reader.get_meta_data()["size"])


def png_size(path: Path) -> tuple[int, int]:
    from PIL import Image

    with Image.open(path) as image:
        return image.size


def test_explain_writes_video_figure_and_maps(ncp_run: Path, lstm_run: Path, flights: Path,
                                              tmp_path: Path) -> None:
    """On a closed-loop flight recorded by `evaluate --video` (a flights/ folder), two runs."""
    result = explain(ExplainConfig(runs=(ncp_run, lstm_run), data=flights, episode=0,
                                   out=tmp_path, frames=5, progress=False))
    ds = open_dataset(flights)
    length = ds.entry(0).length
    assert result.length == length > 5 and result.labels == ("ncp/seed0", "lstm/seed0")
    # the video: one frame per record; input + one column per run, 256 px tiles + label strip
    frames, (width, height) = video_frames(result.video)
    assert frames == length
    assert (width, height) == (3 * 256, 32 + 256)
    # the figure: input row + one row per run, one column per chosen frame, at the stated size
    assert result.columns == tuple(chosen_frames(length, 5))
    assert result.columns[0] == 0 and result.columns[-1] == length - 1 and len(result.columns) == 5
    w_in, h_in = figure_size(3, 5)
    assert png_size(result.figure) == (round(w_in * FIGURE_DPI), round(h_in * FIGURE_DPI))
    # the maps: (R, T, H, W) in [0, 1], and the directions fed with the state carried
    with np.load(result.maps) as saved:
        maps, directions = saved["maps"], saved["directions"]
        assert maps.shape == (2, length, 32, 32) and maps.dtype == np.float16
        assert 0.0 <= maps.min() and maps.max() <= 1.0 and (maps.max(axis=(2, 3)) > 0).all()
        assert list(saved["labels"]) == ["ncp/seed0", "lstm/seed0"]
        assert saved["columns"].tolist() == list(result.columns)
        assert np.allclose(np.linalg.norm(saved["recorded"], axis=1), 1.0, atol=1e-5)
    images = torch.from_numpy(ds.read(0, "image")).permute(0, 3, 1, 2).float() / 255.0
    for r, run in enumerate((ncp_run, lstm_run)):
        policy = load_run(run).policy
        with torch.no_grad():
            whole, _ = policy(images[None])  # the whole flight in one call, from the zero state
        np.testing.assert_allclose(directions[r], whole[0].numpy(), atol=1e-4)


def test_explain_on_a_collected_episode(ncp_run: Path, real_dataset: Path, tmp_path: Path) -> None:
    result = explain(ExplainConfig(runs=(ncp_run,), data=real_dataset, episode=1, out=tmp_path,
                                   batch_size=50, progress=False))
    length = open_dataset(real_dataset).entry(1).length
    assert result.length == length and len(result.columns) == 6
    assert video_frames(result.video)[0] == length
    w_in, h_in = figure_size(2, 6)
    assert png_size(result.figure) == (round(w_in * FIGURE_DPI), round(h_in * FIGURE_DPI))
    with np.load(result.maps) as saved:
        assert saved["maps"].shape == (1, length, 32, 32)


def test_explain_refuses_bad_input(ncp_run: Path, real_dataset: Path, tmp_path: Path) -> None:
    from causalnav.data.synthetic import write_synthetic_dataset

    def run(**changes: object) -> None:
        settings: dict[str, object] = dict(runs=(ncp_run,), data=real_dataset, episode=0,
                                           out=tmp_path / "x", progress=False)
        settings.update(changes)
        explain(ExplainConfig(**settings))  # type: ignore[arg-type]

    with pytest.raises(ConfigError, match=r"--episode 2 is out of range: .* holds episodes 0\.\.1"):
        run(episode=2)
    with pytest.raises(ConfigError, match="out of range"):
        run(episode=-1)
    with pytest.raises(DataError, match="neither a run folder"):
        run(runs=(tmp_path / "no-run",))
    with pytest.raises(DataError, match="does not exist"):
        run(data=tmp_path / "no-data")
    other = write_synthetic_dataset(tmp_path / "big", episodes=2, length=20, image_size=64)
    with pytest.raises(ConfigError, match=r"takes 32x32 frames but .* holds 64x64 frames"):
        run(data=other)
    with pytest.raises(ConfigError, match="unknown saliency method"):
        run(method="grad-cam")
    with pytest.raises(ConfigError, match="frames"):
        run(frames=0)
    assert not (tmp_path / "x").exists()  # nothing written before the inputs are checked
