"""causalnav.evaluation: the closed-loop stage. Cells (:class:`EvalCell`: a task under a
weather), the pilots of :mod:`causalnav.pilots` (a trained run, the expert, the blind baselines
``straight`` and ``forward``) flown trial by trial through the one episode engine into an
evaluation folder, and the closed-loop success table."""

from __future__ import annotations

from causalnav.evaluation.cells import CELL_SETS, PAPER_CELLS, EvalCell, resolve_cells
from causalnav.evaluation.config import EvalConfig, trial_seeds
from causalnav.evaluation.evaluate import evaluate, evaluate_all
from causalnav.evaluation.folders import read_records
from causalnav.pilots import (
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
    "EvalCell",
    "EvalConfig",
    "ForwardPilot",
    "PolicyPilot",
    "StraightPilot",
    "evaluate",
    "evaluate_all",
    "make_pilot",
    "read_records",
    "resolve_cells",
    "trial_seeds",
]
