"""causalnav.pilots: every pilot that flies a policy or stands beside one as a baseline.

Every pilot is a :class:`~causalnav.tasks.rollout.Pilot` and flies through the one episode
engine (:mod:`causalnav.tasks.engine`). ``make_pilot(spec, protocol)`` builds one from its name
on the command line:

- a run folder: :class:`PolicyPilot`, the trained network (the learner as a pilot of its own,
  for evaluation, DAgger and analysis alike);
- ``expert``: :class:`~causalnav.expert.ExpertPilot`, the ceiling, planning on its lidar map;
- ``straight``: :class:`StraightPilot`, straight at the task's current marker (no vision);
- ``forward``: :class:`ForwardPilot`, always forward in the heading frame (ignores the image).

Protocols (:data:`PROTOCOLS`, see :mod:`causalnav.pilots.steering`): ``paper`` (the yaw faces
the marker) and ``free`` (the yaw follows the commanded direction).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from causalnav.pilots.policy import (
    PolicyPilot,
    ProtocolMismatchWarning,
    TaskMismatchWarning,
    load_policy_run,
)
from causalnav.pilots.steering import (
    BASELINE_SPEED,
    PROTOCOL_YAW,
    PROTOCOLS,
    ForwardPilot,
    Steering,
    StraightPilot,
    check_protocol,
)
from causalnav.tasks.rollout import Pilot

if TYPE_CHECKING:
    from causalnav.expert import ExpertConfig

__all__ = [
    "ANY_PROTOCOL",
    "BASELINES",
    "BASELINE_SPEED",
    "PROTOCOLS",
    "PROTOCOL_FREE",
    "PROTOCOL_YAW",
    "WEATHER_BLIND",
    "ForwardPilot",
    "PolicyPilot",
    "ProtocolMismatchWarning",
    "Steering",
    "StraightPilot",
    "TaskMismatchWarning",
    "check_protocol",
    "is_run_spec",
    "load_policy_run",
    "make_pilot",
]

BASELINES = ("expert", "straight", "forward")
#: What a protocol-free pilot's records are filed under: they fly the same under either protocol.
ANY_PROTOCOL = "any"
#: Pilots that never read the image: the weather (a post-process of the frames) cannot change
#: their flight, so one flight in clear weather serves every weather of a task.
WEATHER_BLIND = ("expert", "straight", "forward")
#: Pilots whose commands do not depend on the protocol (the expert and straight face the marker
#: by construction).
PROTOCOL_FREE = ("expert", "straight")


def is_run_spec(spec: str) -> bool:
    """A pilot spec that is a path rather than a baseline name."""
    return spec not in BASELINES


def make_pilot(spec: str, protocol: str, *, expert: ExpertConfig | dict[str, object] | None = None,
               device: str = "cpu") -> Pilot:
    """The pilot named by ``spec`` (a baseline name or a run folder), flown under ``protocol``."""
    check_protocol(protocol)
    if spec == "expert":
        from causalnav.expert import ExpertPilot

        return ExpertPilot(expert)
    if spec == "straight":
        return StraightPilot(BASELINE_SPEED)
    if spec == "forward":
        return ForwardPilot(protocol, BASELINE_SPEED)
    return PolicyPilot.from_run(load_policy_run(spec, baselines=BASELINES), protocol, device=device)
