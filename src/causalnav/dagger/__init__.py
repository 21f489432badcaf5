"""causalnav.dagger: learning to recover. The learner flies with the expert shadowing it
(:class:`~causalnav.expert.shadow.ShadowedFlight`), its flights are written as datasets with the
expert's labels, it is retrained on them beside the expert data, and every round is evaluated
closed loop (:func:`dagger`; the rule and the seeds in :mod:`causalnav.dagger.config`)."""

from __future__ import annotations

from causalnav.dagger.config import DaggerConfig, dagger_seed
from causalnav.dagger.loop import dagger, make_plan
from causalnav.dagger.table import dagger_rows, write_dagger_table

__all__ = ["DaggerConfig", "dagger", "dagger_rows", "dagger_seed", "make_plan", "write_dagger_table"]
