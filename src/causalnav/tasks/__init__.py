"""causalnav.tasks: the scenarios every pilot (the expert, a trained network, a baseline) is
judged on, the Task protocol and registry, and the one rollout loop that flies a pilot through
them.

Importing the package registers ``static``, ``static-detour``, ``static-far``, ``occlusion``,
``chase`` and ``hiking``.
"""

from __future__ import annotations

from causalnav.tasks.base import NavTask
from causalnav.tasks.chase import ChaseConfig, ChaseTask
from causalnav.tasks.detour import DetourConfig, DetourTask
from causalnav.tasks.far import FarStaticTask
from causalnav.tasks.hiking import HikingConfig, HikingTask
from causalnav.tasks.occlusion import OcclusionConfig, OcclusionTask
from causalnav.tasks.protocol import TASKS, Task, make_task, register_task, task_names
from causalnav.tasks.rollout import REASONS, Outcome, Pilot, PilotAbort, rollout
from causalnav.tasks.static import StaticConfig, StaticTask

__all__ = [
    "REASONS",
    "TASKS",
    "ChaseConfig",
    "ChaseTask",
    "DetourConfig",
    "DetourTask",
    "FarStaticTask",
    "HikingConfig",
    "HikingTask",
    "NavTask",
    "OcclusionConfig",
    "OcclusionTask",
    "Outcome",
    "Pilot",
    "PilotAbort",
    "StaticConfig",
    "StaticTask",
    "Task",
    "make_task",
    "register_task",
    "rollout",
    "task_names",
]
