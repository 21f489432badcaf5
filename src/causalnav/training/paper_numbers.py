"""The paper's Tables 1-3 (best validation loss, cosine, n=5) and the names the tables print."""

from __future__ import annotations

#: Paper Tables 1-3 (cosine loss, n=5): task -> world -> model -> (mean, std).
PAPER_VALIDATION: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "static": {
        "forest": {"lstm": (-0.823, 0.006), "odernn": (-0.815, 0.043),
                   "ctgru": (-0.855, 0.001), "ncp": (-0.859, 0.035)},
        "neighborhood": {"lstm": (-0.838, 0.019), "odernn": (-0.855, 0.019),
                         "ctgru": (-0.877, 0.002), "ncp": (-0.855, 0.008)},
    },
    "chase": {
        "forest": {"lstm": (-0.943, 0.028), "odernn": (-0.967, 0.009),
                   "ctgru": (-0.958, 0.017), "ncp": (-0.936, 0.022)},
        "neighborhood": {"lstm": (-0.947, 0.008), "odernn": (-0.953, 0.011),
                         "ctgru": (-0.979, 0.003), "ncp": (-0.975, 0.012)},
    },
    "hiking": {
        "forest": {"lstm": (-0.273, 0.388), "odernn": (-0.896, 0.026),
                   "ctgru": (-0.359, 0.073), "ncp": (-0.676, 0.192)},
        "neighborhood": {"lstm": (-0.781, 0.030), "odernn": (-0.710, 0.003),
                         "ctgru": (-0.725, 0.086), "ncp": (-0.711, 0.013)},
    },
}
PAPER_MODELS = ("lstm", "odernn", "ctgru", "ncp")
PAPER_WORLDS = ("forest", "neighborhood")
TASK_ORDER = ("static", "occlusion", "chase", "hiking")
MODEL_ORDER = ("cnn", "lstm", "odernn", "ctgru", "ncp", "cfc", "wired-cfc")

MODEL_TITLES = {"cnn": "CNN", "lstm": "LSTM", "odernn": "ODE-RNN", "ctgru": "CT-GRU",
                "ncp": "NCP", "cfc": "CfC", "wired-cfc": "Wired CfC"}
WORLD_TITLES = {"forest": "RedWood Forest", "neighborhood": "Neighborhood"}
TASK_TITLES = {
    "static": "Table 1 - short-term navigation (static target)",
    "occlusion": "Static target with occlusion",
    "chase": "Table 2 - chasing objects",
    "hiking": "Table 3 - hiking",
}
