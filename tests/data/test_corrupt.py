"""A damaged chunk: `data info --verify` fails, rerunning `collect` re-collects the episode
(training skips one before the first epoch: tests/training/test_errors.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.collect import CollectConfig, collect
from causalnav.data.reader import open_dataset
from causalnav.data.schema import ARRAY_NAMES
from causalnav.data.store import CorruptEpisodeWarning

FLIGHT_FN = "causalnav.data.synthetic:fly_synthetic_episode"


def _config(out: Path) -> CollectConfig:
    return CollectConfig(episodes=4, image_size=16, seed=0, out=out, flight_fn=FLIGHT_FN, progress=False)


def flip_a_byte(root: Path, group: str, array: str = "image") -> None:
    chunk = sorted(p for p in (root / "episodes" / group / array / "c").rglob("*") if p.is_file())[0]
    raw = bytearray(chunk.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    chunk.write_bytes(bytes(raw))


def test_verify_fails_and_rerunning_collect_repairs_the_dataset(tmp_path: Path) -> None:
    fresh = collect(_config(tmp_path / "fresh"))
    root = collect(_config(tmp_path / "ds"))
    flip_a_byte(root, "000002")
    runner = CliRunner()
    quick = runner.invoke(app, ["data", "info", str(root)])
    assert quick.exit_code == 0  # the quick check cannot see inside a chunk
    verified = runner.invoke(app, ["data", "info", str(root), "--verify"])
    assert verified.exit_code != 0
    assert "000002" in verified.output

    with pytest.warns(CorruptEpisodeWarning, match="000002"):
        collect(_config(root))  # the same command again
    assert any((root / ".corrupt").iterdir())  # set aside, then flown again
    repaired, want = open_dataset(root, verify="full"), open_dataset(fresh, verify="full")
    assert [e.to_dict() for e in repaired.entries] == [e.to_dict() for e in want.entries]
    for entry in want.entries:
        for name in ARRAY_NAMES:
            np.testing.assert_array_equal(repaired.read(entry.slot, name), want.read(entry.slot, name))
    assert runner.invoke(app, ["data", "info", str(root), "--verify"]).exit_code == 0
