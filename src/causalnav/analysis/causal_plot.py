"""Heat maps of the causal coefficients, laid out on the NCP wiring's layers.

Three panels, rows are always the target neuron ``i`` (ordered inter, command, motor on an NCP
wiring, as :meth:`CausalCoefficients.layer_order` gives), with the layer boundaries drawn and
labelled on both axes:

- ``A[i, j]``: source neuron ``j`` in the columns (same order). Diverging colours, symmetric
  range set by the largest *off-diagonal* coupling, so the self terms (the leak, large and
  negative) saturate rather than wash the synapses out.
- ``max_k |B[i, j, k]|``: the strongest modulation of the coupling ``j -> i`` by any one input
  ``k`` (B reduced over its input axis by the maximum of the absolute value).
- ``C[i, k]``: input ``k`` (the sensory layer) in the columns. Diverging, symmetric range.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from causalnav.analysis.causal import CausalCoefficients

__all__ = ["plot_causal"]


def plot_causal(coeffs: CausalCoefficients, path: str | Path, title: str | None = None) -> Path:
    """Write the A / max|B| / C figure to ``path`` (format from the suffix: .png, .pdf, .svg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order, spans = coeffs.layer_order()
    a = coeffs.A[np.ix_(order, order)]
    b = np.abs(coeffs.B).max(axis=2)[np.ix_(order, order)] if coeffs.B.size else a * 0.0
    c = coeffs.C[order]
    input_spans = [(coeffs.input_layer, 0, coeffs.input_size)]

    n, f = coeffs.state_size, coeffs.input_size
    width = 4.0 + 4.0 * (2 + max(f / max(n, 1), 0.5))
    fig, axes = plt.subplots(1, 3, figsize=(min(width, 24.0), 6.0), constrained_layout=True,
                             gridspec_kw={"width_ratios": [1.0, 1.0, max(f / max(n, 1), 0.5)]})  # fmt: skip
    off = a[~np.eye(n, dtype=bool)] if n > 1 else a.ravel()
    a_lim = _limit(off if np.abs(off).max(initial=0.0) > 0 else a)
    panels: list[tuple[Any, NDArray[np.float64], str, str, float, float, list[Any]]] = [
        (axes[0], a, "A = dF/dx  (self terms saturate)", "RdBu_r", -a_lim, a_lim, spans),
        (axes[1], b, "max_k |B[:, :, k]| = max_k |d2F/dx dI_k|", "Reds", 0.0, _limit(b), spans),
        (axes[2], c, "C = dF/dI", "RdBu_r", -_limit(c), _limit(c), input_spans),
    ]
    for ax, data, label, cmap, lo, hi, col_spans in panels:
        image = ax.imshow(data, cmap=cmap, vmin=lo, vmax=hi, interpolation="nearest",
                          aspect="auto")  # fmt: skip
        fig.colorbar(image, ax=ax, shrink=0.8, label="1 / control step")
        ax.set_title(label, fontsize=10)
        _draw_spans(ax, spans, axis="y")
        _draw_spans(ax, col_spans, axis="x")
        ax.set_ylabel("target neuron i")
    axes[0].set_xlabel("source neuron j")
    axes[1].set_xlabel("source neuron j")
    axes[2].set_xlabel(f"input k ({coeffs.input_layer})")
    point = "x0 = 0, I0 = 0" if not (coeffs.x0.any() or coeffs.i0.any()) else "operating point"
    fig.suptitle(title or f"Causal coefficients of {coeffs.model} at {point}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _limit(values: NDArray[np.float64]) -> float:
    top = float(np.abs(values).max(initial=0.0))
    return top if top > 0 else 1.0


def _draw_spans(ax: Any, spans: list[tuple[str, int, int]], axis: str) -> None:
    """Layer boundaries as lines and the layer names as ticks at each layer's middle."""
    centres = [(start + stop - 1) / 2.0 for _, start, stop in spans]
    names = [f"{name}\n({stop - start})" if axis == "x" else f"{name} ({stop - start})"
             for name, start, stop in spans]  # fmt: skip
    for _, _, stop in spans[:-1]:
        line = ax.axhline if axis == "y" else ax.axvline
        line(stop - 0.5, color="black", linewidth=1.0)
    if axis == "y":
        ax.set_yticks(centres, names, fontsize=8)
    else:
        ax.set_xticks(centres, names, fontsize=8)
