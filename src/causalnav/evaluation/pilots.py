"""The pilots of a closed-loop evaluation: a trained run, the expert, and two blind baselines.

Every pilot is a :class:`~causalnav.tasks.rollout.Pilot` and flies through the same rollout
loop. ``make_pilot(spec, protocol)`` builds one from its name on the command line:

- a run folder: :class:`PolicyPilot`, the trained network; it keeps its hidden state and takes
  one frame per 50 ms step (never re-running a 64-frame window);
- ``expert``: :class:`~causalnav.expert.ExpertPilot`, the ceiling, planning on its lidar map;
- ``straight``: :class:`StraightPilot`, straight at the task's current marker, taken from the
  simulator: what needs no vision at all;
- ``forward``: :class:`ForwardPilot`, always the heading frame's forward direction: what a
  network that ignores its image does.

Protocols (:data:`PROTOCOLS`) say what enters a network's command besides its output:

- ``paper``: the yaw faces the task's current marker from the simulator (the authors' oracle);
  the velocity is the flight speed times the policy's direction rotated to the world;
- ``free``: nothing from the simulator enters the command; the yaw follows the commanded
  direction through the ``"velocity"`` yaw rule that collection shares (``--yaw velocity``).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError, DataError, unknown_name
from causalnav.geometry import bearing
from causalnav.tasks.commands import DEFAULT_YAW_RATE, direction_to_action

PROTOCOLS = ("paper", "free")
#: What a protocol-free pilot's records are filed under: they fly the same under either protocol.
ANY_PROTOCOL = "any"
#: Pilots that never read the image: the weather (a post-process of the frames) cannot change
#: their flight, so one flight in clear weather serves every weather of a task.
WEATHER_BLIND = ("expert", "straight", "forward")
#: Pilots whose commands do not depend on the protocol (the expert and straight face the marker
#: by construction).
PROTOCOL_FREE = ("expert", "straight")
#: The yaw rule each protocol flies a direction with.
PROTOCOL_YAW = {"paper": "target", "free": "velocity"}
BASELINES = ("expert", "straight", "forward")
#: Speed of the blind baselines, m/s: the expert's default cruise speed.
BASELINE_SPEED = 2.0


class ProtocolMismatchWarning(UserWarning):
    """A run is flown under the protocol that does not match the yaw rule of its data."""


class TaskMismatchWarning(UserWarning):
    """A run is flown on a task (or world) it was not trained on."""


def check_protocol(protocol: object) -> str:
    """``protocol`` if it is one of :data:`PROTOCOLS`, else ``ConfigError``."""
    if protocol not in PROTOCOLS:
        raise unknown_name("protocol", str(protocol), PROTOCOLS)
    return str(protocol)


class _Steering:
    """What every direction-flying pilot shares: a direction -> the env action, per protocol."""

    def __init__(self, protocol: str, speed: float, yaw_rate: float = DEFAULT_YAW_RATE) -> None:
        self.protocol = check_protocol(protocol)
        self.speed = float(speed)
        self.yaw_rate = float(yaw_rate)
        self.dt = 0.05

    def reset(self, env: Any, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.dt = 1.0 / float(env.control_rate_hz)

    def steer(self, direction: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return direction_to_action(direction, yaw=float(info["yaw"]), speed=self.speed,
                                   rule=PROTOCOL_YAW[self.protocol], position=info["position"],
                                   marker=info.get("marker"), dt=self.dt, yaw_rate=self.yaw_rate)


class ForwardPilot(_Steering):
    """Always ``(1, 0, 0)`` in the heading frame, flown under the protocol."""

    name = "forward"

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        return self.steer(np.array([1.0, 0.0, 0.0]), info)


class StraightPilot:
    """Straight at the task's current marker (``info["marker"]``, from the simulator) at
    ``speed`` m/s, facing it, under either protocol; hovers while the task shows none."""

    name = "straight"

    def __init__(self, speed: float = BASELINE_SPEED) -> None:
        self.speed = float(speed)

    def reset(self, env: Any, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        position, yaw = np.asarray(info["position"], dtype=np.float64), float(info["yaw"])
        marker = info.get("marker")
        if marker is None:
            return np.array([0.0, 0.0, 0.0, yaw], dtype=np.float32)
        offset = np.asarray(marker, dtype=np.float64) - position
        distance = float(np.linalg.norm(offset))
        velocity = self.speed * offset / distance if distance > 1e-9 else np.zeros(3)
        faced = bearing(position, marker)
        return np.array([*velocity, yaw if faced is None else faced], dtype=np.float32)


class PolicyPilot(_Steering):
    """A trained policy flying closed loop: one frame per step, the hidden state carried.

    Args:
        policy: a :class:`~causalnav.models.Policy` (eval mode is set here).
        flight: its :class:`~causalnav.models.FlightSpec` (speed, yaw rule, task, ...).
        protocol: ``"paper"`` or ``"free"``.
        name: the pilot's name in records; source: where it came from (messages).
        device: torch device of the policy.
    """

    def __init__(self, policy: Any, flight: Any, protocol: str, *, name: str = "policy",
                 source: str = "the policy", device: str = "cpu") -> None:
        super().__init__(protocol, flight.speed, flight.yaw_rate)
        self.flight = flight
        self.policy = policy.to(device).eval()
        self.device = device
        self.name = name
        self.source = source
        self.state: Any = None
        wanted = "velocity" if protocol == "free" else "target"
        if flight.yaw != wanted:
            warnings.warn(
                f"{source}: trained on data recorded with --yaw {flight.yaw}, flown under the "
                f"{protocol!r} protocol (which matches --yaw {wanted}); its images and labels carry "
                "another heading behaviour than it will see", ProtocolMismatchWarning, stacklevel=2)

    @classmethod
    def from_run(cls, run: Any, protocol: str, device: str = "cpu") -> PolicyPilot:
        """From a :class:`~causalnav.models.LoadedRun` (see :func:`causalnav.models.load_run`)."""
        return cls(run.policy, run.flight, protocol, name=run.name, source=str(run.path.parent),
                   device=device)

    def reset(self, env: Any, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(env, obs, info)
        size = int(obs["image"].shape[0])
        want = int(self.policy.config.image_size)
        if size != want:
            raise ConfigError(f"{self.source} takes {want}x{want} images but the env renders "
                              f"{size}x{size}; evaluate with --image-size {want}")
        task = getattr(getattr(env, "task", None), "name", None)
        world = getattr(env, "world_kind", None)
        if task is not None and task != self.flight.task and not task.startswith(self.flight.task + "-"):
            warnings.warn(f"{self.source} was trained on the {self.flight.task!r} task and "
                          f"flies {task!r}", TaskMismatchWarning, stacklevel=2)
        elif world is not None and world != self.flight.world:
            warnings.warn(f"{self.source} was trained in the {self.flight.world!r} world and "
                          f"flies in {world!r}", TaskMismatchWarning, stacklevel=2)
        self.state = None

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        import torch

        frame = torch.from_numpy(np.ascontiguousarray(obs["image"])).to(self.device)
        image = frame.permute(2, 0, 1).unsqueeze(0).float().div_(255.0)
        with torch.no_grad():
            direction, self.state = self.policy.step(image, self.state)
        return self.steer(direction[0].double().cpu().numpy(), info)


def is_run_spec(spec: str) -> bool:
    """A pilot spec that is a path rather than a baseline name."""
    return spec not in BASELINES


def load_policy_run(spec: str | Path) -> Any:
    """The :class:`~causalnav.models.LoadedRun` of a run folder, with errors that say what to do."""
    from causalnav.models import load_run

    path = Path(spec)
    if not path.exists():
        raise DataError(f"pilot {str(spec)!r} is neither one of {', '.join(BASELINES)} nor an existing "
                        "run folder (runs/<task>-<world>/<model>/seed<k>)")
    if path.is_dir() and not (path / "best.ckpt").is_file() and not (path / "last.ckpt").is_file():
        raise DataError(f"{path} holds no run (no best.ckpt): give a folder written by causalnav train")
    return load_run(path)


def make_pilot(spec: str, protocol: str, *, expert: Any = None, device: str = "cpu") -> Any:
    """The pilot named by ``spec`` (a baseline name or a run folder), flown under ``protocol``."""
    check_protocol(protocol)
    if spec == "expert":
        from causalnav.expert import ExpertPilot

        return ExpertPilot(expert)
    if spec == "straight":
        return StraightPilot(BASELINE_SPEED)
    if spec == "forward":
        return ForwardPilot(protocol, BASELINE_SPEED)
    return PolicyPilot.from_run(load_policy_run(spec), protocol, device=device)
