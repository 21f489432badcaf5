"""causalnav.expert: the expert pilot, and the expert as a labeller beside any pilot
(:mod:`causalnav.expert.shadow`). It flies a task's scenario on its own lidar voxel map
with the planner, spline and pure pursuit of :mod:`causalnav.planning`, through the same rollout
loop (:func:`causalnav.tasks.rollout`) as every other pilot.
"""

from __future__ import annotations

from causalnav.expert.pilot import ExpertConfig, ExpertPilot
from causalnav.expert.shadow import NoiseConfig, ShadowedFlight, StepLabel, expert_label

__all__ = ["ExpertConfig", "ExpertPilot", "NoiseConfig", "ShadowedFlight", "StepLabel", "expert_label"]
