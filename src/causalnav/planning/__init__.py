"""causalnav.planning: the lidar voxel map, A* over its free voxels, cubic splines and pure
pursuit. Used by the expert to fly and by the tasks to place their markers (both on maps built
from the lidar only)."""

from __future__ import annotations

from causalnav.planning.planner import PlannerConfig, PlanResult, Visibility, plan_path
from causalnav.planning.pursuit import PurePursuit, PursuitConfig
from causalnav.planning.spline import SplinePath
from causalnav.planning.voxel_map import MapConfig, VoxelMap

__all__ = [
    "MapConfig",
    "PlanResult",
    "PlannerConfig",
    "PurePursuit",
    "PursuitConfig",
    "SplinePath",
    "Visibility",
    "VoxelMap",
    "plan_path",
]
