"""``causalnav causal``: the Proposition 1 coefficients of a trained run, saved and drawn.

For a run whose model has a continuous-time cell (:data:`~causalnav.analysis.causal.CAUSAL_MODELS`),
the dynamic-causal-model matrices ``A (N, N)``, ``B (N, N, F)`` and ``C (N, F)`` of its cell's
vector field at ``x = 0, I = 0`` (:func:`~causalnav.analysis.causal.causal_coefficients`), written
to ``OUT``::

    causal.npz    A, B, C, drift, x0, i0, model, neuron_layers, input_layer
                  (:meth:`CausalCoefficients.load_npz` reads it back)
    causal.png    heat maps of A, max_k |B[:, :, k]| and C laid out on the NCP wiring's layers
                  (sensory -> inter -> command -> motor), :func:`plot_causal`
    causal.json   the run, the sizes, the neurons per layer, norms and the largest real part
                  of A's eigenvalues (below 0: the linearised cell is stable at rest)
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError

__all__ = ["CausalConfig", "CausalReport", "causal_report"]


@dataclass(frozen=True)
class CausalConfig:
    """``run``: a run folder or checkpoint file; ``out``: folder for causal.npz/.png/.json."""

    run: Path
    out: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "run", Path(self.run))
        object.__setattr__(self, "out", Path(self.out))


@dataclass(frozen=True)
class CausalReport:
    """What :func:`causal_report` wrote, and the summary it printed into ``causal.json``."""

    npz: Path
    figure: Path
    summary_path: Path
    summary: dict[str, Any]


def causal_report(config: CausalConfig) -> CausalReport:
    """Compute, save and draw the coefficients of ``config.run``'s cell.

    A run whose model has no continuous-time cell is a ConfigError naming the models that
    qualify; a missing run is a DataError.
    """
    from causalnav.analysis.causal import CAUSAL_MODELS, causal_coefficients
    from causalnav.analysis.causal_plot import plot_causal
    from causalnav.analysis.sources import load_runs, run_labels

    (run,) = load_runs([config.run])
    (label,) = run_labels([run])
    model = str(run.meta.get("model"))
    if model not in CAUSAL_MODELS:
        raise ConfigError(
            f"run {run.path.parent} holds a {model!r} model, which has no continuous-time cell "
            f"(no vector field dx/dt = F(x, I) to expand); causal coefficients are defined for "
            f"the models {', '.join(CAUSAL_MODELS)}: give a run of one of them"
        )
    coeffs = causal_coefficients(run.policy)
    config.out.mkdir(parents=True, exist_ok=True)
    npz = coeffs.save_npz(config.out / "causal.npz")
    figure = plot_causal(coeffs, config.out / "causal.png",
                         title=f"{label}: Proposition 1 coefficients at x = 0, I = 0")  # fmt: skip
    eig = np.linalg.eigvals(coeffs.A) if coeffs.state_size else np.zeros(0)
    summary = {
        "run": str(run.path.parent), "label": label, "model": model,
        "state_size": coeffs.state_size, "input_size": coeffs.input_size,
        "neurons_per_layer": dict(Counter(coeffs.neuron_layers)),
        "input_layer": coeffs.input_layer,
        "norms": {"A": float(np.linalg.norm(coeffs.A)), "B": float(np.linalg.norm(coeffs.B)),
                  "C": float(np.linalg.norm(coeffs.C))},
        "max_real_eigenvalue_A": float(eig.real.max()) if eig.size else None,
        "operating_point": "x0 = 0, I0 = 0",
    }  # fmt: skip
    summary_path = config.out / "causal.json"
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    return CausalReport(npz=npz, figure=figure, summary_path=summary_path, summary=summary)
