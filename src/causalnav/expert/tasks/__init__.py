"""The paper's tasks, registered with `causalnav.sim.tasks.register_task` on import:
``static``, ``occlusion``, ``chase``, ``hiking``."""

from __future__ import annotations

from causalnav.expert.tasks.base import MapConfig, NavTask
from causalnav.expert.tasks.chase import ChaseConfig, ChaseTask
from causalnav.expert.tasks.hiking import HikingConfig, HikingTask
from causalnav.expert.tasks.occlusion import OcclusionConfig, OcclusionTask
from causalnav.expert.tasks.static import StaticConfig, StaticTask

__all__ = [
    "ChaseConfig",
    "ChaseTask",
    "HikingConfig",
    "HikingTask",
    "MapConfig",
    "NavTask",
    "OcclusionConfig",
    "OcclusionTask",
    "StaticConfig",
    "StaticTask",
]
