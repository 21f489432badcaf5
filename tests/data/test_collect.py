"""Collection bookkeeping with the synthetic stand-in pilot (fast): slots, attempts, workers,
resume, config checks and errors. The real expert is exercised in test_collect_real.py."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from causalnav.cli.main import app
from causalnav.data.collect import CollectConfig, collect
from causalnav.data.info import dataset_summary
from causalnav.data.manifest import episode_seed
from causalnav.data.reader import open_dataset
from causalnav.errors import ConfigError

FLIGHT_FN = "causalnav.data.synthetic:fly_synthetic_episode"


def _config(out: Path, **kw: object) -> CollectConfig:
    base: dict[str, object] = {"episodes": 5, "image_size": 16, "seed": 0, "out": out,
                               "flight_fn": FLIGHT_FN, "progress": False}
    base.update(kw)
    return CollectConfig(**base)  # type: ignore[arg-type]


def _files(root: Path) -> dict[str, bytes]:
    """Every file's bytes, with the recorded code version blanked (a commit while the tests run
    moves HEAD between two collections)."""
    import re

    return {p.relative_to(root).as_posix(): re.sub(rb'"code_version": "[^"]*"', b'"code_version": ""', p.read_bytes())
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_first_kept_attempt_fills_each_slot(tmp_path: Path) -> None:
    ds = open_dataset(collect(_config(tmp_path / "a")))
    assert [e.slot for e in ds.entries] == [0, 1, 2, 3, 4]
    for e in ds.entries:
        # the synthetic pilot fails exactly the seeds divisible by 4
        seeds = [episode_seed(0, e.slot, j) for j in range(e.attempt + 1)]
        assert all(s % 4 == 0 for s in seeds[:-1]) and seeds[-1] % 4 != 0
        assert e.seed == seeds[-1] and ds.attrs(e.slot)["episode_seed"] == e.seed
        assert e.failures == ("collision",) * e.attempt
    summary = dataset_summary(ds.root, labels=False)
    retries = sum(e.attempt for e in ds.entries)
    assert retries > 0 and summary["failures"] == {"collision": retries}
    assert summary["kept_fraction"] == 5 / (5 + retries)


def test_workers_do_not_change_the_dataset(tmp_path: Path) -> None:
    one = collect(_config(tmp_path / "one", workers=1))
    two = collect(_config(tmp_path / "two", workers=2))
    assert _files(one) == _files(two)


def test_resume_fills_only_missing_slots(tmp_path: Path) -> None:
    import shutil

    full = collect(_config(tmp_path / "full"))
    part = collect(_config(tmp_path / "part"))
    shutil.rmtree(part / "episodes" / "000003")  # as if slot 3 was never finished ...
    (part / ".partial" / "000004-99-dead").mkdir(parents=True)  # ... and slot 4 was killed
    with pytest.warns(UserWarning, match="000003"):
        collect(_config(part))
    assert _files(part) == _files(full)


def test_a_world_that_cannot_host_the_episodes_fails_clearly(tmp_path: Path) -> None:
    # find a slot whose first attempt fails, then allow only one attempt
    slot = next(k for k in range(50) if episode_seed(0, k, 0) % 4 == 0)
    with pytest.raises(ConfigError, match=rf"task 'static' in world 'forest'.*slot {slot} got "
                                          r"no kept episode in 1 attempts \(collision x1\)"):
        collect(_config(tmp_path / "x", episodes=slot + 1, max_attempts=1))


def test_bad_configs_name_the_value(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown world 'moon'"):
        _config(tmp_path, world="moon")
    with pytest.raises(ConfigError, match="unknown weather 'sandstorm'"):
        _config(tmp_path, weather="sandstorm")
    with pytest.raises(ConfigError, match="workers=0"):
        _config(tmp_path, workers=0)
    with pytest.raises(ConfigError, match="episodes=0"):
        _config(tmp_path, episodes=0)
    assert _config(tmp_path, weather="heavy-rain").weather == "HeavyRain-v0"
    with pytest.raises(ConfigError, match="unknown task 'swim'"):
        CollectConfig(task="swim", out=tmp_path / "t", progress=False)
    with pytest.raises(ConfigError, match=r"unknown ExpertConfig field\(s\) \['sped'\]"):
        CollectConfig(expert={"sped": 3.0}, out=tmp_path / "t")
    fast = CollectConfig(expert={"speed": 3.0}, out=tmp_path / "t")
    assert fast.dataset_config()["expert"]["speed"] == 3.0


def test_ray_address_without_ray_is_a_clear_error(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ConfigError, match=r"needs Ray, which is not installed: pip install -e '\.\[cluster\]'"):
        collect(_config(tmp_path / "r", ray_address="ray://nowhere:10001"))


def test_cli_refuses_another_config_in_an_existing_folder(tmp_path: Path) -> None:
    out = collect(_config(tmp_path / "d"))
    res = CliRunner().invoke(app, ["collect", "--episodes", "5", "--image-size", "32",
                                   "--out", str(out), "--no-progress"])
    assert res.exit_code != 0
    assert isinstance(res.exception, ConfigError)
    assert "different config" in str(res.exception) and "config.image_size" in str(res.exception)


def test_cli_refuses_an_image_size_no_model_can_take(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["collect", "--image-size", "16", "--episodes", "1",
                                      "--out", str(tmp_path / "ds")])
    assert result.exit_code != 0
    assert "at least 30 px" in str(result.exception) + result.output
    assert not (tmp_path / "ds").exists()


def test_legacy_pilot_name_of_the_expert_resumes(tmp_path: Path) -> None:
    """Datasets written before the tasks stage store the expert as a function path (under the
    key ``pilot``, the name ``flight_fn`` had then); the same collection resumes into them (same
    config), and new ones store the expert's name under ``flight_fn``."""
    from causalnav.data.collect import LEGACY_DEFAULT_FLIGHT_FN
    from causalnav.data.store import DatasetWriter

    new = CollectConfig(task="static", episodes=2, image_size=32, out=tmp_path / "new", progress=False)
    assert new.dataset_config()["flight_fn"] == "expert" and "pilot" not in new.dataset_config()
    legacy = CollectConfig(task="static", episodes=2, image_size=32, out=tmp_path / "old",
                           flight_fn=LEGACY_DEFAULT_FLIGHT_FN, progress=False)
    assert legacy.flight_fn == "expert"
    stored = {k: v for k, v in new.dataset_config().items() if k != "flight_fn"}
    stored["pilot"] = LEGACY_DEFAULT_FLIGHT_FN
    DatasetWriter(tmp_path / "old", stored, requested_episodes=2, val_fraction=0.2, split_seed=0)
    from causalnav.data.collect import _stored_config

    assert _stored_config(legacy)["pilot"] == LEGACY_DEFAULT_FLIGHT_FN  # matches what is on disk
    assert "flight_fn" not in _stored_config(legacy)
    DatasetWriter(tmp_path / "old", _stored_config(legacy), requested_episodes=2, val_fraction=0.2,
                  split_seed=0)  # no "different config" refusal


def test_a_dataset_written_before_the_flight_fn_rename_resumes(tmp_path: Path) -> None:
    """A manifest that stores the flight function under its old key ``pilot`` is the same
    collection: rerunning the command fills the missing slot with the episode an uninterrupted
    run makes, and the manifest keeps the key it was written with."""
    import json
    import shutil

    full = collect(_config(tmp_path / "full"))
    old = collect(_config(tmp_path / "old"))
    manifest = json.loads((old / "manifest.json").read_text())
    manifest["config"]["pilot"] = manifest["config"].pop("flight_fn")  # as written before the rename
    manifest["episodes"] = [e for e in manifest["episodes"] if e["slot"] != 3]
    (old / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    shutil.rmtree(old / "episodes" / "000003")
    collect(_config(old))
    episodes = {k: v for k, v in _files(full).items() if k.startswith("episodes/")}
    assert {k: v for k, v in _files(old).items() if k.startswith("episodes/")} == episodes
    assert len(episodes) > 5
    config = json.loads((old / "manifest.json").read_text())["config"]
    assert config["pilot"] == FLIGHT_FN and "flight_fn" not in config
    assert [e.slot for e in open_dataset(old).entries] == [0, 1, 2, 3, 4]
