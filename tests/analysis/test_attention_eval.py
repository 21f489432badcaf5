"""`causalnav attention` on real runs: re-rendered target masks, the table and its references,
which frames are scored; bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from causalnav.analysis.attention_eval import (
    PAPER_WEATHERS,
    AttentionConfig,
    NoTargetFramesError,
    attention_on_target,
    sample_frames,
)
from causalnav.analysis.attention_table import MASK_LABEL, UNIFORM_LABEL
from causalnav.analysis.rerender import Rerenderer, reproduction_error
from causalnav.analysis.sources import camera_of
from causalnav.data.export import project_points
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError, DataError

MAX_FRAMES, MIN_PIXELS = 60, 4


def is_red(pixels: np.ndarray) -> np.ndarray:
    """The target cube's saturated red (lit or shaded), not the forest's browns."""
    p = pixels.astype(np.int32)
    return (p[..., 0] > 80) & (p[..., 0] > 4 * p[..., 1]) & (p[..., 0] > 4 * p[..., 2])


@pytest.fixture(scope="module")
def sample(real_dataset: Path) -> dict[int, object]:
    """The attention command's frame sample, re-rendered: slot -> RenderedFrames."""
    ds = open_dataset(real_dataset)
    chosen = sample_frames({e.slot: e.length for e in ds.entries}, MAX_FRAMES, 0)
    with Rerenderer(ds) as renderer:
        return {slot: renderer.render(slot, records) for slot, records in chosen.items()}


def test_rerendered_mask_is_where_the_recorded_target_is(real_dataset: Path,
                                                         sample: dict[int, object]) -> None:
    ds = open_dataset(real_dataset)
    checked = 0
    for slot, frames in sample.items():
        assert reproduction_error(ds, slot, frames) == 0.0  # the state gives back the recording
        images, target = ds.read(slot, "image"), ds.read(slot, "target")
        position, quaternion = ds.read(slot, "position"), ds.read(slot, "quaternion")
        camera = camera_of(ds.attrs(slot))
        for k, i in enumerate(frames.records):
            mask = frames.target_mask[k]
            if mask.sum() < MIN_PIXELS:
                continue
            checked += 1
            recorded = images[i]
            assert is_red(recorded[mask]).mean() > 0.9  # the mask covers the recorded red cube
            # (the world's red distractors are elsewhere; a mask moved off the cube is not red)
            assert is_red(recorded[np.roll(mask, (6, 6), axis=(0, 1))]).mean() < 0.5
            (u, v), = project_points(target[i][None], position[i], quaternion[i], camera, 32)
            rows, cols = np.nonzero(mask)  # the target's centre projects into the mask's box
            assert rows.min() - 1 <= v <= rows.max() + 2 and cols.min() - 1 <= u <= cols.max() + 2
    assert checked >= 5


def test_attention_table_scores_visible_frames_only(ncp_run: Path, lstm_run: Path,
                                                    real_dataset: Path, sample: dict[int, object],
                                                    tmp_path: Path) -> None:
    result = attention_on_target(AttentionConfig(
        runs=(ncp_run, lstm_run), data=real_dataset, out=tmp_path, split="all",
        weathers=("clear", "fog"), max_frames=MAX_FRAMES, min_pixels=MIN_PIXELS, resamples=200,
        progress=False))  # fmt: skip
    rows = result.table.rows
    # one row per run x weather, then the two references
    assert [(r.model, r.weather) for r in rows] == [
        ("ncp/seed0", "Clear-v0"), ("ncp/seed0", "Fog-v0"),
        ("lstm/seed0", "Clear-v0"), ("lstm/seed0", "Fog-v0"),
        (UNIFORM_LABEL, "any"), (MASK_LABEL, "any"),
        ("ncp untrained", "Clear-v0"), ("lstm untrained", "Clear-v0")]  # fmt: skip
    uniform, best = rows[-4], rows[-3]
    assert (uniform.mean, uniform.ci_lo, uniform.ci_hi) == (1.0, 1.0, 1.0)
    assert all(r.mean <= best.mean and r.ci_lo <= r.mean <= r.ci_hi for r in (*rows[:-4], *rows[-2:]))
    assert all(r.reference for r in rows[-4:]) and rows[-2].frames == rows[0].frames
    # the scored frames are exactly the sampled ones whose target covers MIN_PIXELS or more
    visible = {(slot, int(i)) for slot, f in sample.items()
               for i, m in zip(f.records, f.target_mask, strict=True) if m.sum() >= MIN_PIXELS}
    scores = result.scores
    assert set(zip(scores.slots.tolist(), scores.records.tolist(), strict=True)) == visible
    assert 0 < len(visible) < MAX_FRAMES == scores.sampled
    assert (scores.mask_pixels >= MIN_PIXELS).all() and scores.scores.shape == (2, 2, len(visible))
    assert all(r.frames == len(visible) for r in rows)
    assert (scores.mask >= np.nanmax(scores.scores, axis=(0, 1)) - 1e-9).all()
    # the files
    with result.files["csv"].open() as f:
        assert len(list(csv.DictReader(f))) == 8  # 4 run x weather rows, 2 references, 2 untrained twins
    assert "| *uniform map (reference)* | any | 1.00 | [1.00, 1.00]" in result.files["markdown"].read_text()
    assert result.files["histogram"].stat().st_size > 0
    with np.load(result.files["scores"]) as saved:
        np.testing.assert_array_equal(saved["scores"], scores.scores)


def test_attention_refuses_bad_input(ncp_run: Path, real_dataset: Path, tmp_path: Path) -> None:
    from causalnav.data.synthetic import write_synthetic_dataset

    def run(**changes: object) -> None:
        settings: dict[str, object] = dict(runs=(ncp_run,), data=real_dataset, out=tmp_path / "x",
                                           weathers=("clear",), max_frames=5, progress=False)
        settings.update(changes)
        attention_on_target(AttentionConfig(**settings))  # type: ignore[arg-type]

    assert AttentionConfig(runs=(ncp_run,), data=real_dataset, out=tmp_path).weathers == \
        ("Clear-v0", "Fog-v0", "LightRain-v0", "HeavyRain-v0") and len(PAPER_WEATHERS) == 4
    # 2 episodes: no test split; the error says which splits there are
    with pytest.raises(DataError, match=r"no episode in the 'test' split \(it holds train 1, val 1\)"):
        run()
    with pytest.raises(NoTargetFramesError, match="shows the target"):  # a DataError the pipeline skips
        run(split="all", min_pixels=10_000)
    other = write_synthetic_dataset(tmp_path / "big", episodes=2, length=20, image_size=64)
    with pytest.raises(ConfigError, match=r"takes 32x32 frames but .* holds 64x64 frames"):
        run(data=other)
    with pytest.raises(DataError, match="does not exist"):
        run(data=tmp_path / "none")
    with pytest.raises(DataError, match="neither a run folder"):
        run(runs=(tmp_path / "none",))
    with pytest.raises(ConfigError, match="unknown weather"):
        run(weathers=("sandstorm",))
    with pytest.raises(ConfigError, match="twice"):
        run(weathers=("fog", "Fog-v0"))
    with pytest.raises(ConfigError, match="unknown split"):
        run(split="holdout")
    with pytest.raises(ConfigError, match="max_frames"):
        run(max_frames=0)
