"""The models benchmark runs end to end (small settings) and ends with its JSON line."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "models.py"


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
    for key in ("ltc_speedup_vs_ncps", "ltc_max_abs_diff_vs_ncps", "ltc_time_over_fused_lstm",
                "ltc_step_ms", "cnn_windows_per_s", "ncp_windows_per_s"):  # fmt: skip
        assert key in figures and figures[key] >= 0
    assert figures["ltc_max_abs_diff_vs_ncps"] <= 1e-5
    assert any("Training step" in line for line in lines)
