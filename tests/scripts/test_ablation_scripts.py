"""scripts/ablation_avoid.sh and scripts/ablation_augment.sh end to end at tiny sizes, on the suite's
tiny table4 results folder (tests/conftest.py::table4_tiny; its static dataset, copied, also feeds
the avoid script): every row's records are
there with the trials asked, on the same starts, and a rerun trains and flies nothing."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # minutes of CPU

ROOT = Path(__file__).resolve().parents[2]
KEY = "cnn-seed0-static-forest"
SIZES = {"TRIALS": "1", "MODELS": "cnn", "EPOCHS": "1", "WINDOW": "16", "STRIDE": "8",
         "DAGGER_EPISODES": "1", "DAGGER_EPOCHS": "1", "WORKERS": "1"}


def _script(name: str, *args: Path, **env: str) -> str:
    done = subprocess.run(["bash", str(ROOT / "scripts" / name), *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, "MUJOCO_GL": "egl", **SIZES, **env}, cwd=ROOT, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


def _records(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "episodes.jsonl").read_text().splitlines()]


def _snapshot(root: Path) -> dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in root.rglob("episodes.jsonl")}


def _rerun(name: str, out: Path, *args: Path, **env: str) -> list[str]:
    """Rerun the script; the commands it timed this time (times.log's new lines)."""
    before, flown = len((out / "times.log").read_text().splitlines()), _snapshot(out)
    _script(name, out, *args, **env)
    assert _snapshot(out) == flown  # no record written again, none added
    return (out / "times.log").read_text().splitlines()[before:]


def test_avoid_rows_fly_the_same_starts_and_resume(table4_tiny: Path, tmp_path: Path) -> None:
    data = tmp_path / "data"
    shutil.copytree(table4_tiny / "data" / "static-forest-yaw-velocity", data)  # relabelled in place
    out = tmp_path / "avoid"
    printed = _script("ablation_avoid.sh", out, data)
    cells = ("static-clear", "static-detour-clear")
    starts = set()
    for row in ("target", "avoid", "avoid-dagger"):
        for pilot, protocol in ((KEY, "free"), ("expert", "any"), ("straight", "any"), ("forward", "free")):
            for cell in cells:
                folder = out / f"eval-{row}" / pilot / protocol / "forest" / cell
                records = _records(folder)
                assert [r["trial"] for r in records] == [0] and records[0]["seed"] == 777
                starts.add((cell, records[0]["episode_seed"]))
    assert len(starts) == len(cells)  # every row and pilot flew the same start per cell
    runs = {row: json.loads((out / f"eval-{row}" / KEY / "free" / "forest" / "static-clear" / "settings.json")
                            .read_text())["run"] for row in ("target", "avoid", "avoid-dagger")}
    assert runs["avoid-dagger"] == str((out / "dagger" / "cnn" / "round-1" / "runs" / "static-forest" / "cnn" / "seed0").resolve())
    assert len(set(runs.values())) == 3
    assert json.loads(Path(runs["avoid-dagger"], "config.json").read_text())["train"]["label"] == "avoid"
    # the avoid row is the DAgger folder's round 0, copied, not flown twice
    assert (_records(out / "eval-avoid" / KEY / "free" / "forest" / "static-clear")
            == _records(out / "dagger" / "cnn" / "round-0" / "eval" / KEY / "free" / "forest" / "static-clear"))
    assert (data / "relabel" / "avoid").is_dir()
    assert "cnn avoid - target: pooled" in printed and "| avoid+dagger | cnn | static-detour-clear | 1 |" in printed
    again = _rerun("ablation_avoid.sh", out, data)
    assert not [line for line in again if "causalnav train" in line or "causalnav dagger" in line], again


def test_augmented_rows_copy_settings_reuse_table4_cells_and_resume(table4_tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "augment"
    cells = "static-clear static-detour-clear"  # one table4 flew, one it did not
    printed = _script("ablation_augment.sh", out, table4_tiny, CELLS=cells)
    plain = table4_tiny / "runs" / "yaw-velocity" / "static-forest" / "cnn" / "seed0"
    aug = out / "runs-augmented" / "static-forest" / "cnn" / "seed0"
    a, p = (json.loads((r / "config.json").read_text()) for r in (aug, plain))
    assert a["train"]["augment"] == ["photometric"] and p["train"]["augment"] == []
    ignore = {"augment", "out", "progress_bar"}
    assert {k: v for k, v in a["train"].items() if k not in ignore} == {k: v for k, v in p["train"].items() if k not in ignore}
    assert a["model"] == p["model"]
    for row in ("plain", "augmented"):
        for pilot, protocol in ((KEY, "free"), ("expert", "any"), ("straight", "any"), ("forward", "free")):
            for cell in cells.split():
                if pilot != KEY and cell != "static-clear":
                    continue  # the baselines' clear flights stand for every weather (they do not look)
                records = _records(out / f"eval-{row}" / pilot / protocol / "forest" / cell)
                assert [r["trial"] for r in records] == [0] and records[0]["seed"] == 0
    # table4 flew static-clear at the same seed and trials: copied; static-detour-clear it did not fly
    table4 = table4_tiny / "evals" / KEY / "free" / "forest" / "static-clear"
    assert _records(out / "eval-plain" / KEY / "free" / "forest" / "static-clear") == _records(table4)
    assert f"reused {table4}" in printed and f"flying {KEY} static-detour-clear: not flown" in printed
    assert "- cnn augmented - plain: pooled" in printed and (out / "rows.md").is_file()
    again = _rerun("ablation_augment.sh", out, table4_tiny, CELLS=cells)
    assert not [line for line in again if "causalnav train" in line], again
