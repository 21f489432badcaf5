"""A writer killed mid-episode never leaves an episode that reads as complete."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from causalnav.data.reader import open_dataset
from causalnav.data.store import DatasetWriter

WRITER = """
import sys
import causalnav
from causalnav.data.store import DatasetWriter
from causalnav.data.synthetic import make_synthetic_episode
root = sys.argv[1]
config = {"task": "static", "world": "synthetic", "image_size": 48}
writer = DatasetWriter(root, config, requested_episodes=50, val_fraction=0.2)
ep = make_synthetic_episode(length=1500, image_size=48, seed=0)
for slot in range(50):
    if slot not in writer.finished_slots:
        writer.write(slot, ep, seed=0, attempt=0)
"""


def _partial_has_chunks(root: Path) -> bool:
    partial = root / ".partial"
    return partial.is_dir() and any(p.is_file() and "/c/" in p.as_posix() for p in partial.rglob("*"))


@pytest.mark.filterwarnings("ignore:.*was written by causalnav.*:UserWarning")
def test_killed_writer_leaves_only_complete_episodes(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    proc = subprocess.Popen([sys.executable, str(script), str(root)])
    try:
        deadline = time.monotonic() + 60
        # wait until one episode is complete and the next one is half written
        while time.monotonic() < deadline:
            done = root / "episodes" / "000000"
            if done.is_dir() and _partial_has_chunks(root):
                break
            time.sleep(0.005)
        else:
            pytest.fail("the writer never got to a half-written episode")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _partial_has_chunks(root) or (root / "episodes").is_dir()
    ds = open_dataset(root, verify="full")
    assert not ds.skipped
    assert len(ds.entries) >= 1
    for entry in ds.entries:
        assert ds.read_episode(entry.slot).length == 1500
    # every group under episodes/ is complete, whether or not the manifest lists it yet
    config = {"task": "static", "world": "synthetic", "image_size": 48}
    writer = DatasetWriter(root, config, requested_episodes=50, val_fraction=0.2)
    assert not (root / ".partial").exists()
    assert writer.finished_slots == set(range(len(writer.finished_slots)))
    assert writer.finished_slots >= {e.slot for e in ds.entries}
