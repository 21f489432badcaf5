"""Every script in ``benchmarks/`` runs at a tiny size and ends with its JSON line of figures, so
that no benchmark's options or defaults rot (``models.py`` and ``saliency.py`` are run by
``tests/models/test_benchmark.py`` and ``tests/analysis/test_benchmark.py``).

Each script runs as a user runs it (``python benchmarks/<name>.py ... --json``, a subprocess with
this process's environment: one torch and Mesa thread). The figures are ratios or rates measured
in that run, so the tests check they are there and consistent, never how fast they are.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
#: Scripts tested elsewhere (their own options, in process).
TESTED_ELSEWHERE = {"models.py": "tests/models/test_benchmark.py",
                    "saliency.py": "tests/analysis/test_benchmark.py"}


def run_script(name: str, *args: str, timeout: float = 600.0) -> tuple[dict[str, Any], str]:
    """Run ``benchmarks/<name>`` with ``args`` and ``--json``; (the last line's figures, stdout).
    Fails with the script's stderr when it exits non-zero."""
    result = subprocess.run([sys.executable, str(BENCHMARKS / name), *args, "--json"], cwd=ROOT,
                            capture_output=True, text=True, timeout=timeout, env=dict(os.environ),
                            check=False)
    assert result.returncode == 0, f"{name} {' '.join(args)} exited {result.returncode}:\n{result.stderr[-3000:]}"
    lines = result.stdout.strip().splitlines()
    assert len(lines) >= 2, f"{name} printed no table before its JSON line:\n{result.stdout}"
    figures = json.loads(lines[-1])
    assert isinstance(figures, dict)
    return figures, result.stdout


def positive(figures: dict[str, Any], *keys: str) -> None:
    for key in keys:
        assert key in figures, f"missing figure {key!r}; have {sorted(figures)}"
        value = figures[key]
        assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (key, value)


def test_every_benchmark_script_has_a_test() -> None:
    """A new script in benchmarks/ gets a tiny-size test here (or names the test that runs it)."""
    here = Path(__file__).read_text()
    for script in sorted(BENCHMARKS.glob("*.py")):
        if script.name in TESTED_ELSEWHERE:
            assert (ROOT / TESTED_ELSEWHERE[script.name]).is_file()
            assert script.stem in (ROOT / TESTED_ELSEWHERE[script.name]).read_text()
        else:
            assert f'run_script("{script.name}"' in here, f"benchmarks/{script.name} has no tiny-size test"


def test_weather_cost() -> None:
    figures, _ = run_script("weather_cost.py", "--size", "32", "--repeats", "2")
    assert figures["size"] == 32
    positive(figures, "copy_ms", "float_pass_ms", "fog_ms", "heavy_rain_ms")
    assert figures["fog_vs_copy"] == pytest.approx(figures["fog_ms"] / figures["copy_ms"], rel=0.05, abs=0.1)


def test_airsim_rpc() -> None:
    figures, _ = run_script("airsim_rpc.py", "--steps", "3", "--sizes", "32")
    positive(figures, "mujoco_steps_per_s_32px", "airsim_steps_per_s_32px", "ping_ms_32px")
    assert figures["airsim_vs_mujoco_32px"] == pytest.approx(
        figures["airsim_steps_per_s_32px"] / figures["mujoco_steps_per_s_32px"], rel=1e-3)
    assert "mujoco_steps_per_s_128px" not in figures  # --sizes picks the sizes


@pytest.mark.slow
def test_sim_throughput_defaults_do_not_crash_on_unplaced_targets() -> None:
    """The frame breakdown over flight views skips static-task resets that place no target
    (``--json`` with its defaults raised ``KeyError: 'target'``); tiny timings, 3 states."""
    figures, out = run_script("sim_throughput.py", "--seconds", "0.05", "--rounds", "1", "--states", "3")
    positive(figures, "env_steps_per_s_culled_64", "env_step_culled_vs_unculled_128", "flight_frame_ms_64_culled",
             "frame_ms_64_culled", "lidar_sweeps_per_s", "env_rss_mb")
    assert figures["culled_frames_identical"] == 1.0
    assert figures["culled_frames_compared"] == 2 * 3 * 3  # 2 worlds, 3 sizes, 3 world seeds x 1 state
    assert "flight views" in out


#: A static-task reset in the forest (default env) that places no target (found by a scan of 0..59).
UNPLACED_SEED = 34


@pytest.mark.slow
def test_flight_states_skips_resets_that_place_no_target() -> None:
    """Every pose of ``flight_states`` comes from a reset that placed a target, across a seed
    whose placement fails (one of the benchmark's default 60 states from seed 0)."""
    import importlib.util

    import gymnasium as gym

    from causalnav.sim.registry import DEFAULT_ENV_IDS

    spec = importlib.util.spec_from_file_location("bench_sim_throughput", BENCHMARKS / "sim_throughput.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    env = gym.make(DEFAULT_ENV_IDS["forest"], image_size=32, task="static")
    try:
        assert "target" not in env.reset(seed=UNPLACED_SEED)[1]  # the premise
        seeds = []
        for _ in module.flight_states(env, 2, UNPLACED_SEED - 1):
            assert env.unwrapped.markers.visible[0]
            seeds.append(env.unwrapped.episode_seed)
        assert len(seeds) == 2 and UNPLACED_SEED not in seeds
    finally:
        env.close()


@pytest.mark.slow
def test_closed_loop() -> None:
    figures, _ = run_script("closed_loop.py", "--steps", "5", "--repeats", "1", "--trials", "2", "--eval-rounds", "1",
                            "--size", "32")
    assert figures["image_size"] == 32
    positive(figures, "closed_loop_steps_per_s", "env_steps_per_s", "unculled_env_steps_per_s",
             "episodes_per_min_1w", "episodes_per_min_2w", "episodes_per_min_1w_warm", "episodes_per_min_2w_warm")
    assert figures["evaluate_2w_vs_1w"] == pytest.approx(
        figures["episodes_per_min_2w_warm"] / figures["episodes_per_min_1w_warm"], rel=1e-3)
    assert figures["evaluate_2w_vs_1w_cold"] == pytest.approx(
        figures["episodes_per_min_2w"] / figures["episodes_per_min_1w"], rel=1e-3)


@pytest.mark.slow
def test_collect_throughput() -> None:
    figures, out = run_script("collect_throughput.py", "--episodes", "1", "--sizes", "32")
    positive(figures, "records_per_s_1w_32", "records_per_s_2w_32", "bytes_per_record_32")
    assert figures["same_dataset_32"] is True  # 1 and 2 workers collect the same dataset
    assert 0 < figures["expert_success_static_clear"] <= 1
    assert "ratio vs 1w" in out


@pytest.mark.slow
def test_dagger() -> None:
    figures, _ = run_script("dagger.py", "--episodes", "1", "--image-size", "32")
    positive(figures, "collect_records_per_s", "dagger_labelled_records_per_s", "collect_records")
    assert figures["dagger_vs_collect"] == pytest.approx(
        figures["dagger_labelled_records_per_s"] / figures["collect_records_per_s"], rel=1e-2)


@pytest.mark.slow
def test_detour() -> None:
    figures, out = run_script("detour.py", "--seeds", "1", "--worlds", "forest", "--workers", "1",
                              "--image-size", "32")
    assert figures["seeds_per_world"] == 1 and figures["image_size"] == 32
    for task in ("static", "detour"):
        assert 0 <= figures[f"{task}_placement_rate_forest"] <= 1
    assert "static-detour" in out


@pytest.mark.slow
def test_expert_success() -> None:
    figures, _ = run_script("expert_success.py", "--episodes", "1", "--tasks", "static", "--worlds", "forest",
                            "--image-size", "32")
    assert 0 <= figures["expert_success_static_forest"] <= 1
    assert sum(figures["reasons_static_forest"].values()) == 1
    assert figures["expert_success_static_clear"] == figures["expert_success_static_forest"]


@pytest.mark.slow
def test_paper_cost() -> None:
    figures, out = run_script("paper_cost.py", "--preset", "smoke", "--quick", "--steps", "20", "--repeats", "1",
                              "--threads", "1")
    assert figures["preset"] == "smoke"
    positive(figures, "expert_s_per_record", "closed_loop_s_per_step", "projected_collect_h", "projected_train_h",
             "projected_evaluate_h", "runs", "trials")
    assert "preset smoke" in out


def test_train_throughput() -> None:
    figures, out = run_script("train_throughput.py", "--batch", "1", "--steps", "4", "--repeats", "1",
                              "--models", "cnn", "--threads", "1", "--runs-at-once", "--rounds", "1")
    positive(figures, "train_windows_per_s_cnn_2x1", "train_windows_per_s_cnn_1x2")
    assert figures["train_2x1_vs_1x2"] == pytest.approx(
        figures["train_windows_per_s_cnn_2x1"] / figures["train_windows_per_s_cnn_1x2"], rel=1e-3)
    assert (figures["batch"], figures["steps"], figures["threads"]) == (1, 4, 1)
    positive(figures, "head_eager_ms", "head_fused_ms", "train_windows_per_s_cnn", "train_windows_per_s_cnn_eager",
             "validation_step_fused_vs_eager")
    assert figures["head_fused_vs_eager"] == pytest.approx(figures["head_eager_ms"] / figures["head_fused_ms"],
                                                           rel=1e-3)
    assert figures["train_step_fused_vs_eager"] == pytest.approx(
        figures["train_windows_per_s_cnn"] / figures["train_windows_per_s_cnn_eager"], rel=1e-3)
    assert "goal >= 2.5" in out
