"""`causalnav causal` on real runs: npz + figure for an NCP, a clear refusal for an LSTM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from causalnav.analysis import CAUSAL_MODELS, CausalCoefficients, causal_coefficients
from causalnav.analysis.causal_report import CausalConfig, causal_report
from causalnav.cli.main import app
from causalnav.errors import ConfigError, DataError
from causalnav.models import load_run


def test_causal_writes_coefficients_and_figure(ncp_run: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["causal", "--run", str(ncp_run), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    saved = CausalCoefficients.load_npz(tmp_path / "causal.npz")
    again = causal_coefficients(load_run(ncp_run).policy)
    np.testing.assert_array_equal(saved.A, again.A)
    np.testing.assert_array_equal(saved.B, again.B)
    assert saved.model == "ncp" and set(saved.neuron_layers) == {"inter", "command", "motor"}
    assert (tmp_path / "causal.png").stat().st_size > 0 and (tmp_path / "causal.json").is_file()


def test_causal_refuses_models_without_a_continuous_time_cell(lstm_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"'lstm' model.*defined for the models ncp, odernn") as err:
        causal_report(CausalConfig(run=lstm_run, out=tmp_path / "x"))
    assert all(name in str(err.value) for name in CAUSAL_MODELS)
    assert not (tmp_path / "x").exists()
    with pytest.raises(DataError, match="neither a run folder"):
        causal_report(CausalConfig(run=tmp_path / "none", out=tmp_path / "x"))
