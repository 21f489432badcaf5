"""`causalnav sim preview` writes a labelled, non-blank contact sheet and a fly-through."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.errors import ConfigError
from causalnav.sim.preview import PreviewConfig, weather_rows


@pytest.mark.slow
def test_preview_command_writes_a_contact_sheet_and_a_video(tmp_path: Path) -> None:
    out, video = tmp_path / "sheet" / "preview.png", tmp_path / "fly.gif"
    result = CliRunner().invoke(app, ["sim", "preview", "--world", "forest", "--weather", "heavy-rain", "--seed", "3",
                                      "--image-size", "32", "--seconds", "1", "--columns", "3", "--out", str(out),
                                      "--video", str(video)])
    assert result.exit_code == 0, result.output
    sheet = imageio.imread(out)
    assert sheet.ndim == 3 and sheet.shape[0] > 200 and sheet.shape[1] > 150
    rgb = sheet[..., :3].astype(float)
    assert rgb.std() > 20  # pictures and labels, not a blank page
    assert (rgb.mean(axis=2) < 200).mean() > 0.2  # a good share of the page is image tiles
    clip = imageio.mimread(video)
    assert len(clip) == 21 and clip[0].shape[:2] == (32, 32)
    assert not np.array_equal(clip[0], clip[-1])  # the drone moved


def test_weather_rows_put_the_chosen_weather_first() -> None:
    rows = weather_rows("heavy-rain", all_weathers=True)
    assert rows[0] == "HeavyRain-v0" and {"Clear-v0", "Fog-v0", "LightRain-v0"} <= set(rows[1:])
    assert weather_rows(None, all_weathers=False) == ["Clear-v0"]
    with pytest.raises(ConfigError, match="sandstorm"):
        weather_rows("sandstorm", all_weathers=True)


def test_bad_preview_settings_raise_clear_errors() -> None:
    with pytest.raises(ConfigError, match="image_size"):
        PreviewConfig(image_size=33)
    with pytest.raises(ConfigError, match="columns"):
        PreviewConfig(columns=0)


def test_cli_reports_user_errors_in_one_line_with_exit_code_2(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "causalnav.cli.main", "sim", "preview", "--world", "moon",
                           "--out", str(tmp_path / "p.png")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "moon" in proc.stderr and "forest" in proc.stderr
    assert not (tmp_path / "p.png").exists()
