"""The flight settings a dataset was recorded with: the recorded pilot's speed, yaw rule and turn
rate. A network trained on the dataset flies with the same settings (the run stores them).

They come from the collection's config in the manifest (``expert``: the settings given to the
pilot), else from the first episode's ``pilot_config`` attribute (``expert`` in older datasets);
settings neither holds take the rollout's defaults (:mod:`causalnav.tasks.commands`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from causalnav.data.schema import pilot_config
from causalnav.tasks.commands import DEFAULT_YAW_RATE

#: The yaw rule of data that names none (the paper's: face the marker).
DEFAULT_YAW_RULE = "target"


@dataclass(frozen=True)
class RecordedFlight:
    """``speed``: flight speed of the recorded pilot, m/s; ``yaw``: its yaw rule (``"target"`` or
    ``"velocity"``); ``yaw_rate``: its turn rate under the ``"velocity"`` rule, rad/s."""

    speed: float
    yaw: str
    yaw_rate: float


def recorded_flight(dataset: Any) -> RecordedFlight:
    """The :class:`RecordedFlight` of ``dataset`` (a :class:`~causalnav.data.reader.Dataset` with
    at least one readable episode).

    Without a stored ``speed`` it is the median commanded speed (m/s) of the first episode's
    moving records (0 when it never moves).
    """
    first = dataset.attrs(dataset.entries[0].slot)
    settings = dataset.config.get("expert") or pilot_config(first)
    if "speed" in settings:
        speed = float(settings["speed"])
    else:
        command = dataset.read(dataset.entries[0].slot, "command")
        moving = np.linalg.norm(command[:, :3], axis=1)
        speed = float(np.median(moving[moving > 1e-3])) if (moving > 1e-3).any() else 0.0
    return RecordedFlight(speed=speed, yaw=str(settings.get("yaw", DEFAULT_YAW_RULE)),
                          yaw_rate=float(settings.get("yaw_rate", DEFAULT_YAW_RATE)))
