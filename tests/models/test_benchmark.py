"""The models benchmark runs end to end (small settings) and ends with its JSON line."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "models.py"


@pytest.mark.slow
def test_benchmark_quick_json(capsys: pytest.CaptureFixture[str]) -> None:
    spec = importlib.util.spec_from_file_location("bench_models", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    threads = torch.get_num_threads()
    try:
        rc = module.main(["--quick", "--json", "--image-size", "64", "--models", "cnn,ncp"])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(lines[-1])
    # the ratios are the ratios of the times measured in the same run (printed as 6 digits)
    ratio = figures["ncps_ltc_ms"] / figures["ltc_ms"]
    assert figures["ltc_speedup_vs_ncps"] == pytest.approx(ratio, rel=1e-4)
    assert figures["ltc_time_over_fused_lstm"] == pytest.approx(
        figures["ltc_ms"] / figures["fused_lstm_ms"], rel=1e-4)
    # windows/s is the batch over the timed step, and a flight step of a cnn is faster than a
    # training step of 8 x 64 frames
    for name in ("cnn", "ncp"):
        assert figures[f"{name}_windows_per_s"] > 0
        assert figures[f"{name}_flight_step_ms"] < 1e3 * 8 / figures[f"{name}_windows_per_s"]
    # and the benchmark checked that our LTC computes ncps' numbers
    assert figures["ltc_max_abs_diff_vs_ncps"] <= 1e-5
    assert any("Training step" in line for line in lines)
