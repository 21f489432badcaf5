"""causalnav.analysis: what the networks look at, and why.

- :mod:`~causalnav.analysis.saliency`: per-frame saliency maps ``float32 (N, H, W)`` in
  [0, 1] by VisualBackProp (:func:`visual_backprop`) and integrated gradients
  (:func:`integrated_gradients`), and how well two methods agree (:func:`saliency_agreement`).
- :mod:`~causalnav.analysis.attention`: the attention-on-target score of a map on the target's
  mask (1 = no preference, 0 = never on target) and bootstrap intervals of mean scores.
- :mod:`~causalnav.analysis.causal`: the dynamic-causal-model coefficients A ``(N, N)``,
  B ``(N, N, F)``, C ``(N, F)`` of the paper's Proposition 1 for continuous-time cells
  (:func:`causal_coefficients`), the paper's tanh LTC with its closed form (:class:`TanhLTC`),
  and their heat maps (:func:`plot_causal`).
- The commands' library functions: :func:`explain` (``causalnav explain``: saliency video,
  Figure-1 layout and maps of one flight), :func:`attention_on_target` (``causalnav attention``:
  the score per run x weather on re-rendered target masks) and :func:`causal_report`
  (``causalnav causal``: the coefficients of a run, saved and drawn).
"""

from causalnav.analysis.attention import (
    MeanInterval,
    attention_score,
    attention_scores,
    bootstrap_mean,
    dilate_masks,
)
from causalnav.analysis.attention_eval import (
    PAPER_WEATHERS,
    AttentionConfig,
    AttentionResult,
    attention_on_target,
)
from causalnav.analysis.causal import (
    CAUSAL_MODELS,
    CausalCoefficients,
    TanhLTC,
    VectorField,
    causal_coefficients,
    operating_point,
    register_vector_field,
    vector_field,
)
from causalnav.analysis.causal_plot import plot_causal
from causalnav.analysis.causal_report import CausalConfig, CausalReport, causal_report
from causalnav.analysis.explain import ExplainConfig, ExplainResult, explain
from causalnav.analysis.saliency import (
    SALIENCY_METHODS,
    SaliencyAgreement,
    as_image_batch,
    integrated_gradients,
    normalize_maps,
    overlay_saliency,
    saliency,
    saliency_agreement,
    visual_backprop,
)

__all__ = [
    "CAUSAL_MODELS",
    "PAPER_WEATHERS",
    "SALIENCY_METHODS",
    "AttentionConfig",
    "AttentionResult",
    "CausalCoefficients",
    "CausalConfig",
    "CausalReport",
    "ExplainConfig",
    "ExplainResult",
    "MeanInterval",
    "SaliencyAgreement",
    "TanhLTC",
    "VectorField",
    "as_image_batch",
    "attention_on_target",
    "attention_score",
    "attention_scores",
    "bootstrap_mean",
    "causal_coefficients",
    "causal_report",
    "dilate_masks",
    "explain",
    "integrated_gradients",
    "normalize_maps",
    "operating_point",
    "overlay_saliency",
    "plot_causal",
    "register_vector_field",
    "saliency",
    "saliency_agreement",
    "vector_field",
    "visual_backprop",
]
