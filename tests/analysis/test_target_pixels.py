"""The target cube's size in pixels over recorded frames (re-rendered masks)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from causalnav.analysis.target_pixels import target_pixels
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError

FIXTURES = Path(__file__).parents[1] / "sim" / "fixtures"


@pytest.mark.parametrize("name", ["v0-static-forest-32", "v0-static-neighborhood-32"])
def test_target_grows_as_the_expert_closes_in_and_matches_the_projection(name: str) -> None:
    ds = open_dataset(FIXTURES / name)
    got = target_pixels(ds, stride=5)
    assert len(got.first) == 1 and len(got.pixels) == math.ceil(ds.entries[0].length / 5)
    assert got.pixels[0] == got.first[0]
    # the expert reaches the cube: the last sampled frames show it much larger than the first
    assert got.distance[-1] < got.distance[0] / 3
    assert got.pixels[-3:].max() > max(4 * got.first[0], 4)
    # a 0.5 m cube at distance d covers about (0.5 / (2 d tan 45 deg) * 32)^2 px when fully in view
    far = (got.distance > 4.0) & (got.pixels > 0)
    expected = (0.5 / (2.0 * got.distance[far]) * 32) ** 2
    ratio = got.pixels[far] / expected
    assert far.sum() >= 3 and 0.3 < float(np.median(ratio)) < 4.0
    s = got.summary()
    assert s["episodes"] == 1 and s["image_size"] == 32 and 0.0 < s["frames_share_visible"] <= 1.0


def test_bad_stride_is_refused() -> None:
    ds = open_dataset(FIXTURES / "v0-static-forest-32")
    with pytest.raises(ConfigError, match="stride=0"):
        target_pixels(ds, stride=0)


def test_the_command_prints_the_summary_as_json() -> None:
    import json

    from typer.testing import CliRunner

    from causalnav.cli.main import app

    result = CliRunner().invoke(app, ["data", "target-pixels", str(FIXTURES / "v0-static-forest-32"),
                                      "--stride", "20", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["episodes"] == 1 and summary["image_size"] == 32 and summary["frames"] >= 5
