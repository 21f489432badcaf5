"""causalnav.evaluation: the closed-loop stage. Pilots (a trained run, the expert, the blind
baselines ``straight`` and ``forward``), cells (a task under a weather), trials flown through
the one rollout loop into an evaluation folder, and the closed-loop success table."""

from __future__ import annotations

from causalnav.evaluation.cells import CELL_SETS, PAPER_CELLS, Cell, resolve_cells
from causalnav.evaluation.evaluate import EvalConfig, evaluate, read_records, trial_seeds
from causalnav.evaluation.pilots import (
    BASELINES,
    PROTOCOLS,
    ForwardPilot,
    PolicyPilot,
    StraightPilot,
    make_pilot,
)

__all__ = [
    "BASELINES",
    "CELL_SETS",
    "PAPER_CELLS",
    "PROTOCOLS",
    "Cell",
    "EvalConfig",
    "ForwardPilot",
    "PolicyPilot",
    "StraightPilot",
    "evaluate",
    "make_pilot",
    "read_records",
    "resolve_cells",
    "trial_seeds",
]
