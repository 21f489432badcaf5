"""The learner as a pilot: a trained policy flying closed loop, one frame per 50 ms step.

:class:`PolicyPilot` keeps the network's hidden state across steps (never re-running a 64-frame
window), turns each frame into the network's input with the policy's own recipe
(:func:`causalnav.models.inputs.frames_to_input`, the one training reads its windows with) and
flies the direction it outputs under a protocol (:class:`~causalnav.pilots.steering.Steering`).
Evaluation, DAgger and analysis all fly a network through it.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from causalnav.errors import ConfigError, DataError
from causalnav.pilots.steering import Steering
from causalnav.sim.contract import FlightEnv

if TYPE_CHECKING:
    import torch

    from causalnav.models import FlightSpec, LoadedRun, Policy

__all__ = ["PolicyPilot", "ProtocolMismatchWarning", "TaskMismatchWarning", "load_policy_run"]


class ProtocolMismatchWarning(UserWarning):
    """A run is flown under the protocol that does not match the yaw rule of its data."""


class TaskMismatchWarning(UserWarning):
    """A run is flown on a task (or world) it was not trained on."""


class PolicyPilot(Steering):
    """A trained policy flying closed loop: one frame per step, the hidden state carried.

    Args:
        policy: a :class:`~causalnav.models.Policy` (eval mode is set here).
        flight: its :class:`~causalnav.models.FlightSpec` (speed, yaw rule, task, ...).
        protocol: ``"paper"`` or ``"free"``.
        name: the pilot's name in records; source: where it came from (messages).
        device: torch device of the policy.
    """

    def __init__(self, policy: Policy, flight: FlightSpec, protocol: str, *, name: str = "policy",
                 source: str = "the policy", device: str = "cpu") -> None:
        super().__init__(protocol, flight.speed, flight.yaw_rate)
        self.flight = flight
        self.policy = policy.to(device).eval()
        self.device = device
        self.name = name
        self.source = source
        self.state: torch.Tensor | None = None
        wanted = "velocity" if protocol == "free" else "target"
        if flight.yaw != wanted:
            warnings.warn(
                f"{source}: trained on data recorded with --yaw {flight.yaw}, flown under the "
                f"{protocol!r} protocol (which matches --yaw {wanted}); its images and labels carry "
                "another heading behaviour than it will see", ProtocolMismatchWarning, stacklevel=2)

    @classmethod
    def from_run(cls, run: LoadedRun, protocol: str, device: str = "cpu") -> PolicyPilot:
        """From a :class:`~causalnav.models.LoadedRun` (see :func:`causalnav.models.load_run`)."""
        return cls(run.policy, run.flight, protocol, name=run.name, source=str(run.path.parent),
                   device=device)

    def reset(self, env: FlightEnv, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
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

        from causalnav.models.inputs import frames_to_input

        image = frames_to_input(obs["image"][None], device=self.device)  # (1, 3, H, W)
        with torch.no_grad():
            direction, self.state = self.policy.step(image, self.state)
        return self.steer(direction[0].double().cpu().numpy(), info)


def load_policy_run(spec: str | Path, *, baselines: tuple[str, ...] = ()) -> LoadedRun:
    """The :class:`~causalnav.models.LoadedRun` of a run folder, with errors that say what to do
    (``baselines``: the other pilot names the message offers)."""
    from causalnav.models import load_run

    path = Path(spec)
    if not path.exists():
        names = f"one of {', '.join(baselines)} nor " if baselines else ""
        raise DataError(f"pilot {str(spec)!r} is neither {names}an existing "
                        "run folder (runs/<task>-<world>/<model>/seed<k>)")
    if path.is_dir() and not (path / "best.ckpt").is_file() and not (path / "last.ckpt").is_file():
        raise DataError(f"{path} holds no run (no best.ckpt): give a folder written by causalnav train")
    return load_run(path)
