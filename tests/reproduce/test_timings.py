"""The reproduce run's seconds per stage reach timings.json after every stage, so a killed run
keeps what its finished stages took, and a resumed run adds to the totals."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from causalnav.reproduce.pipeline import TIMINGS_FILE, _Timings


def test_every_finished_stage_is_on_disk_before_the_run_ends(tmp_path: Path) -> None:
    def on_disk() -> dict:
        return json.loads((tmp_path / TIMINGS_FILE).read_text())

    first = _Timings(tmp_path)
    with first.stage("collect"):
        time.sleep(0.01)
    run = on_disk()["runs"][-1]
    assert set(run["seconds"]) == {"collect"} and run["seconds"]["collect"] >= 0.01 and run["finished"] is None
    with pytest.raises(RuntimeError), first.stage("train"):
        raise RuntimeError("train failed")
    assert set(on_disk()["runs"][-1]["seconds"]) == {"collect", "train"}
    first.save(finished=True)
    # a second run into the folder (a resume): its own entry, totals over both
    second = _Timings(tmp_path)
    with second.stage("collect"):
        pass
    totals = second.save(finished=True)
    stored = on_disk()
    assert len(stored["runs"]) == 2 and all(r["finished"] for r in stored["runs"])
    assert totals == stored["total_seconds"]
    assert totals["collect"] == pytest.approx(sum(r["seconds"]["collect"] for r in stored["runs"]))
    assert totals["train"] == stored["runs"][0]["seconds"]["train"]
