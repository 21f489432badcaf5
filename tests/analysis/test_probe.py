"""The privileged probe: can a fresh conv head read the target's bearing (and the expert's label)
from a dataset's frames, on held-out episodes?"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from causalnav.analysis.probe import (
    AVOID_QUANTITIES,
    QUANTITIES,
    ProbeConfig,
    markdown,
    probe,
    probe_quantities,
    write_probe,
)
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError


def test_the_bearing_is_the_targets_azimuth_from_the_heading(real_dataset: Path) -> None:
    ds = open_dataset(real_dataset)
    slot = ds.split("train")[0].slot
    in_view, q = probe_quantities(ds, slot)
    assert set(q) == set(QUANTITIES) - set(AVOID_QUANTITIES) and in_view.mean() > 0.8  # not relabelled
    # recorded with the target-facing yaw: the target stays near the image centre
    assert np.degrees(np.nanmedian(np.abs(q["target bearing"][in_view]))) < 10
    # the bearing from the geometry: rotate the target's offset into the heading frame by hand
    k = int(np.argmax(in_view))
    w, x, y, z = ds.read(slot, "quaternion")[k]
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    d = ds.read(slot, "target")[k] - ds.read(slot, "position")[k]
    forward, left = d[0] * math.cos(yaw) + d[1] * math.sin(yaw), -d[0] * math.sin(yaw) + d[1] * math.cos(yaw)
    assert math.isclose(q["target bearing"][k], math.atan2(left, forward), abs_tol=1e-9)
    label = ds.read(slot, "label")[k]
    assert math.isclose(q["label lateral"][k], math.atan2(label[1], label[0]), abs_tol=1e-6)


def test_the_probe_scores_each_quantity_against_the_constant_and_reproduces(real_dataset: Path,
                                                                            tmp_path: Path) -> None:
    ds = open_dataset(real_dataset)
    config = ProbeConfig(epochs=2, max_frames=48, seed=3)
    rows = probe(ds, config)
    assert [r.quantity for r in rows] == [q for q in QUANTITIES if q not in AVOID_QUANTITIES]
    for r in rows:
        assert r.train_frames <= 48 and r.val_frames <= 48 and r.val_frames > 0
        assert np.isfinite([r.train_r2, r.val_r2, r.val_corr, r.val_median_error_deg]).all()
        assert r.constant_median_error_deg >= 0 and r.reads_it == (r.val_r2 > 0 and r.val_median_error_deg < r.constant_median_error_deg)
    assert probe(ds, config) == rows  # seeded: the same heads, the same scores
    mirrored = probe(ds, ProbeConfig(epochs=1, max_frames=48, seed=3, flip=True))
    assert [m.train_frames for m in mirrored] == [2 * r.train_frames for r in rows]
    keypoints = ProbeConfig(epochs=1, max_frames=48, seed=3, readout="keypoints")
    read = probe(ds, keypoints)
    assert [r.quantity for r in read] == [r.quantity for r in rows] and read != rows
    assert np.isfinite([r.val_r2 for r in read]).all()
    assert "`keypoints` head" in markdown(read, "d", keypoints)
    with pytest.raises(ConfigError, match="unknown readout 'pool'"):
        ProbeConfig(readout="pool")
    md, js = write_probe(rows, tmp_path / "probe", str(real_dataset), config)
    assert md.read_text().count("\n| ") == 1 + len(rows) and len(json.loads(js.read_text())["rows"]) == len(rows)
    with pytest.raises(ConfigError, match="epochs=0"):
        ProbeConfig(epochs=0)


def test_a_relabelled_dataset_gets_the_avoid_rows(real_dataset: Path, tmp_path: Path) -> None:
    import shutil

    from causalnav.data.relabel import read_relabelled, relabel
    from causalnav.expert.avoid import CLEAR, UNSEEN

    copy = Path(shutil.copytree(real_dataset, tmp_path / "ds"))
    relabel(copy)
    ds = open_dataset(copy)
    slot = ds.split("train")[0].slot
    _, q = probe_quantities(ds, slot)
    avoid, kinds = read_relabelled(ds, slot)
    avoid = avoid.astype(np.float64)
    np.testing.assert_allclose(q["avoid lateral"], np.arctan2(avoid[:, 1], avoid[:, 0]))
    np.testing.assert_allclose(q["avoid vertical"], np.arcsin(np.clip(avoid[:, 2], -1, 1)))
    # the detour: what the avoid label adds to the target's bearing; none where it is the target
    # direction (the corridor free, or the target out of view)
    target_kind = np.isin(kinds, (CLEAR, UNSEEN))
    assert target_kind.any()
    np.testing.assert_allclose(q["avoid detour"][target_kind], 0.0, atol=1e-5)
    np.testing.assert_allclose(np.sin(q["avoid detour"]), np.sin(q["avoid lateral"] - q["target bearing"]), atol=1e-9)
    rows = probe(ds, ProbeConfig(epochs=1, max_frames=48, seed=3))
    assert [r.quantity for r in rows] == list(QUANTITIES)
    assert np.isfinite([r.val_r2 for r in rows]).all()
    only = probe(ds, ProbeConfig(epochs=1, max_frames=48, seed=3, quantities=("avoid lateral", "target bearing")))
    assert [r.quantity for r in only] == ["avoid lateral", "target bearing"]
    assert only[0] == rows[QUANTITIES.index("avoid lateral")]  # the same head as in the full probe
    with pytest.raises(ConfigError, match="probe quantities \\['avoid'\\]; choose one or more of"):
        ProbeConfig(quantities=("avoid",))
