"""The saliency benchmark runs end to end (small settings) and ends with its JSON line."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "saliency.py"


def test_benchmark_quick_json(capsys: pytest.CaptureFixture[str]) -> None:
    spec = importlib.util.spec_from_file_location("bench_saliency", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    threads = torch.get_num_threads()
    try:
        rc = module.main(["--quick", "--json", "--image-size", "64", "--batch", "2", "--ig-steps", "4"])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    figures = json.loads(lines[-1])
    for key in ("visual_backprop_ms_per_frame_64", "visual_backprop_over_forward",
                "forward_ms_per_frame_64", "integrated_gradients_ms_per_frame_64"):  # fmt: skip
        assert figures[key] > 0
    assert any("baseline" in line for line in lines[:-1])
