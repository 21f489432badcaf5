"""The contact sheet: one real frame under every weather, written as a PNG and read back."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np

from causalnav.weather import WEATHER_NAMES, weather_sheet


def test_sheet_of_every_weather_at_128_px(scene128, tmp_path: Path) -> None:
    scene = scene128
    sheet, names = weather_sheet(scene.rgb, scene.depth, columns=4, episode_seed=1, step=3)
    assert names == list(WEATHER_NAMES)
    rows = -(-len(names) // 4)
    assert sheet.shape == (rows * 130 - 2, 4 * 130 - 2, 3)
    path = tmp_path / "weather_sheet.png"
    iio.imwrite(path, sheet)
    back = iio.imread(path)
    np.testing.assert_array_equal(back, sheet)
    tiles = [
        back[r * 130 : r * 130 + 128, c * 130 : c * 130 + 128]
        for r in range(rows)
        for c in range(4)
    ]
    np.testing.assert_array_equal(tiles[names.index("Clear-v0")], scene.rgb)
    for name, tile in zip(names, tiles, strict=False):
        assert tile.std() > 10, f"{name} tile is blank"
        if name != "Clear-v0":
            assert (tile != scene.rgb).any(axis=2).mean() > 0.03, (
                f"{name} tile equals the clear frame"
            )
