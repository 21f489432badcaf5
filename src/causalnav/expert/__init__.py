"""causalnav.expert: the lidar voxel map, the planner, spline and pure pursuit, the paper's
tasks (``static``, ``occlusion``, ``chase``, ``hiking``) and the expert pilot that records them.

Importing this package loads neither mujoco nor the env; the tasks register themselves when
``causalnav.expert.tasks`` is imported (``causalnav.sim.tasks.make_task`` does so on demand).
"""

from __future__ import annotations

from causalnav.expert.pilot import ExpertConfig, ExpertResult, fly_expert_episode
from causalnav.expert.planner import PlannerConfig, PlanResult, Visibility, plan_path
from causalnav.expert.pursuit import PurePursuit, PursuitConfig
from causalnav.expert.spline import SplinePath
from causalnav.expert.voxel_map import VoxelMap

__all__ = [
    "ExpertConfig",
    "ExpertResult",
    "PlanResult",
    "PlannerConfig",
    "PurePursuit",
    "PursuitConfig",
    "SplinePath",
    "Visibility",
    "VoxelMap",
    "fly_expert_episode",
    "plan_path",
]
