"""causalnav.reproduce: one command from nothing to the paper's tables and a report.

``reproduce(load_preset("smoke"), Path("results"))`` runs collect, train, the validation table,
the closed-loop cells (both protocols, with the baselines), the analysis and the report, reusing
what an earlier run into the same folder finished.
"""

from __future__ import annotations

from causalnav.reproduce.pipeline import STAGES, Plan, Result, reproduce
from causalnav.reproduce.preset import PRESET_NAMES, Preset, load_preset

__all__ = ["PRESET_NAMES", "STAGES", "Plan", "Preset", "Result", "load_preset", "reproduce"]
