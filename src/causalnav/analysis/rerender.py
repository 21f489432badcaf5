"""Re-render recorded frames from their stored simulator state: clear RGB, depth, target mask.

Every episode stores ``qpos``, ``qvel`` and ``mocap_pos`` per record (the drone and every
marker), its env id, episode seed and world seed. :class:`Rerenderer` rebuilds the episode's
world once (``env.reset(seed=episode_seed, options={"world_seed": world_seed})``), restores the
state of each requested record and renders it without weather, with segmentation, so the
target cube's exact mask is ``seg == env.unwrapped.target_geom_id``.

:func:`weathered` applies a weather to re-rendered frames with the stream
:func:`causalnav.weather.frame_rng` ``(episode_seed, record)``, the one the recording used, so
``weathered(clear, depth, recorded weather)`` gives back the recorded images (see
:func:`reproduction_error`) and any other weather gives the frames the drone would have seen.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.data.relabel import recorded_world_kwargs
from causalnav.data.schema import MOCAP_POS, QPOS, QVEL
from causalnav.errors import DataError

if TYPE_CHECKING:
    from causalnav.data.reader import Dataset
    from causalnav.weather import Weather

__all__ = ["RenderedFrames", "Rerenderer", "recorded_world_kwargs", "reproduction_error", "weathered"]

STATE_ARRAYS = (QPOS, QVEL, MOCAP_POS)


@dataclass(frozen=True, eq=False)
class RenderedFrames:
    """Re-rendered records of one episode.

    Attributes:
        records: ``int64 (K,)`` record indices (0 = the frame after reset).
        rgb: ``uint8 (K, H, W, 3)``, clear weather.
        depth: ``float32 (K, H, W)``, metres along the optical axis.
        target_mask: ``bool (K, H, W)``, pixels of the target cube (marker 0).
    """

    records: NDArray[np.int64]
    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    target_mask: NDArray[np.bool_]


class Rerenderer:
    """``with Rerenderer(dataset) as r: frames = r.render(slot, records)``.

    One env per (env id, image size), reset to an episode's world when a record of another
    episode is asked for; the envs are closed on exit.
    """

    def __init__(self, dataset: Dataset) -> None:
        self.dataset = dataset
        self._envs: dict[tuple[str, int], Any] = {}
        self._current: dict[tuple[str, int], int] = {}

    def __enter__(self) -> Rerenderer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Close every env opened so far."""
        for env in self._envs.values():
            env.close()
        self._envs.clear()
        self._current.clear()

    def _env_for(self, slot: int) -> Any:
        from causalnav.sim.registry import ENV_WORLDS, make_env

        attrs = self.dataset.attrs(slot)
        missing = [k for k in ("env_id", "image_size", "episode_seed", "world_seed") if k not in attrs]
        if missing:
            raise DataError(f"{self.dataset.root} episode {slot} lacks the attributes {missing} "
                            "needed to re-render it; re-collect it with this causalnav")
        key = (str(attrs["env_id"]), int(attrs["image_size"]))
        if key not in self._envs:
            if key[0] not in ENV_WORLDS:
                raise DataError(f"{self.dataset.root} episode {slot} was recorded in env "
                                f"{key[0]!r}, which this causalnav does not register")
            self._envs[key] = make_env(key[0], image_size=key[1],
                                       **recorded_world_kwargs(attrs, f"{self.dataset.root} episode {slot}"))
        env = self._envs[key]
        if self._current.get(key) != slot:
            options = None if attrs["world_seed"] is None else {"world_seed": int(attrs["world_seed"])}
            env.reset(seed=int(attrs["episode_seed"]), options=options)
            # the cube the episode was recorded with (collect --target-size; 0.5 m before)
            size = (attrs.get("task_config") or {}).get("target_size")
            if size is not None:
                env.unwrapped.set_marker_size(0, float(size))
            self._current[key] = slot
        return env.unwrapped

    def render(self, slot: int, records: Sequence[int] | NDArray[np.integer]) -> RenderedFrames:
        """Clear RGB, depth and target mask of ``records`` of episode ``slot``."""
        records = np.asarray(records, dtype=np.int64)
        length = self.dataset.entry(slot).length
        if records.size and (records.min() < 0 or records.max() >= length):
            raise DataError(f"episode {slot} has records 0..{length - 1}, not {records.tolist()}")
        env = self._env_for(slot)
        state = {name: self.dataset.read(slot, name) for name in STATE_ARRAYS}
        size = int(self.dataset.attrs(slot)["image_size"])
        rgb = np.empty((len(records), size, size, 3), np.uint8)
        depth = np.empty((len(records), size, size), np.float32)
        mask = np.empty((len(records), size, size), bool)
        target = env.target_geom_id
        for k, i in enumerate(records):
            env.restore_sim_state({name: values[i] for name, values in state.items()})
            frame = env.render_frame(segmentation=True)
            rgb[k], depth[k], mask[k] = frame.rgb, frame.depth, frame.seg == target
        return RenderedFrames(records=records, rgb=rgb, depth=depth, target_mask=mask)


def weathered(frames: RenderedFrames, weather: Weather, episode_seed: int) -> NDArray[np.uint8]:
    """``uint8 (K, H, W, 3)``: the clear frames under ``weather``, each with the stream of its
    record (``frame_rng(episode_seed, record)``), as the recording would have drawn it."""
    from causalnav.weather import frame_rng

    out = np.empty_like(frames.rgb)
    for k, i in enumerate(frames.records):
        out[k] = weather.apply(frames.rgb[k], frames.depth[k], frame_rng(int(episode_seed), int(i)))
    return out


def reproduction_error(dataset: Dataset, slot: int, frames: RenderedFrames) -> float:
    """Mean absolute difference (0..255) between the recorded images and the re-rendered frames
    under the episode's own weather: 0 when the stored state reproduces the recording."""
    from causalnav.weather import make_weather

    attrs = dataset.attrs(slot)
    weather = make_weather(str(attrs.get("weather", "Clear-v0")),
                           float(attrs.get("weather_intensity", 1.0)))
    again = weathered(frames, weather, int(attrs["episode_seed"]))
    if not len(frames.records):
        return 0.0
    recorded = dataset.read(slot, "image")[frames.records]
    return float(np.abs(recorded.astype(np.int16) - again.astype(np.int16)).mean())
