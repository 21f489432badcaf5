"""The pilot names a closed-loop evaluation takes, as the later stages read them from evaluation.

The pilots themselves (the trained network, the protocol steering, the baselines, ``make_pilot``)
live in :mod:`causalnav.pilots`, where evaluation, DAgger and analysis all import them; this
module keeps the names ``report`` and ``reproduce`` import from evaluation.
"""

from __future__ import annotations

from causalnav.pilots import BASELINES, PROTOCOLS

__all__ = ["BASELINES", "PROTOCOLS"]
