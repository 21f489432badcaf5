"""causalnav.expert: the expert pilot. It flies a task's scenario on its own lidar voxel map
with the planner, spline and pure pursuit of :mod:`causalnav.planning`, through the same rollout
loop (:func:`causalnav.tasks.rollout`) as every other pilot.
"""

from __future__ import annotations

from causalnav.expert.pilot import ExpertConfig, ExpertPilot

__all__ = ["ExpertConfig", "ExpertPilot"]
