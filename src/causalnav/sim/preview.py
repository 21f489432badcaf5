"""A quick look at a world: a contact sheet (rows = weathers, columns = frames along a short flight)
and an optional fly-through video.

The flight is free flight with a small reactive pilot that steers around the world's obstacles (it
reads the world's occupancy truth; it is only for the preview, the expert plans on the lidar map).
Frames are rendered once without weather; each weather is then applied to the recorded RGB + depth
with the frame's own random stream (`frame_rng(episode_seed, step)`), as a dataset re-render would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from causalnav.errors import ConfigError
from causalnav.sim.camera import Frame, validate_image_size

VIDEO_SUFFIXES = (".mp4", ".gif")


@dataclass(frozen=True)
class PreviewConfig:
    """What `make_preview` shows.

    Attributes:
        world: world kind ("forest", "neighborhood").
        weather: weather id or alias shown in the first row (and in the video); None = Clear-v0.
        all_weathers: add a row for every other registered weather.
        seed: episode seed (world, start pose and weather streams derive from it).
        image_size: camera resolution in px.
        columns: frames per row, spread evenly over the flight.
        seconds: flight duration in s (20 frames per s).
        speed: flight speed in m/s.
    """

    world: str = "forest"
    weather: str | None = None
    all_weathers: bool = True
    seed: int = 0
    image_size: int = 128
    columns: int = 6
    seconds: float = 6.0
    speed: float = 2.0

    def __post_init__(self) -> None:
        validate_image_size(self.image_size)
        if not isinstance(self.columns, int) or not 1 <= self.columns <= 20:
            raise ConfigError(f"columns={self.columns!r} must be an integer in [1, 20]")
        if not (math.isfinite(self.seconds) and 0.1 <= self.seconds <= 120.0):
            raise ConfigError(f"seconds={self.seconds!r} must be in [0.1, 120] s")
        if not (math.isfinite(self.speed) and 0.0 < self.speed <= 5.0):
            raise ConfigError(f"speed={self.speed!r} must be in (0, 5] m/s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed={self.seed!r} must be a non-negative integer")

    @property
    def steps(self) -> int:
        """Control steps of the flight."""
        return max(1, round(self.seconds * 20))


def weather_rows(chosen: str | None, all_weathers: bool) -> list[str]:
    """Weather ids of the sheet's rows: the chosen one first, then (optionally) all other registered ones."""
    from causalnav.weather import WEATHER_NAMES
    from causalnav.weather.registry import resolve_weather_name

    first = resolve_weather_name(chosen) if chosen is not None else "Clear-v0"
    rest = [n for n in WEATHER_NAMES if n != first] if all_weathers else []
    return [first, *rest]


def _free_heading(env: object, position: np.ndarray, yaw: float, look: float) -> float | None:
    """The heading closest to `yaw` whose next `look` m are free of obstacles (None if none is)."""
    world = env.world  # type: ignore[attr-defined]
    for offset in (0.0, *(s * d for d in np.deg2rad([15, 30, 45, 60, 90, 120, 150, 180]) for s in (1, -1))):
        heading = yaw + offset
        ray = position + np.linspace(0.5, look, 8)[:, None] * np.array([math.cos(heading), math.sin(heading), 0.0])
        if not world.occupied(ray, margin=0.8).any():
            return heading
    return None


def fly_preview(env: object, steps: int, speed: float) -> list[Frame]:
    """Fly the unwrapped env (already reset) for `steps` control steps; return the clear frames (steps + 1)."""
    frames = [env.render_frame()]  # type: ignore[attr-defined]
    altitude = float(env.position[2])  # type: ignore[attr-defined]
    for _ in range(steps):
        pos, yaw = env.position, env.yaw  # type: ignore[attr-defined]
        heading = _free_heading(env, pos, yaw, look=max(3.0, 2.0 * speed))
        if heading is None:
            action = np.array([0.0, 0.0, 0.0, yaw + math.pi / 4], np.float32)
        else:
            v = speed * np.array([math.cos(heading), math.sin(heading)])
            action = np.array([v[0], v[1], altitude - pos[2], heading], np.float32)
        _, _, terminated, _, _ = env.step(action)  # type: ignore[attr-defined]
        frames.append(env.render_frame())  # type: ignore[attr-defined]
        if terminated:
            break
    return frames


def _sheet_figure(tiles: list[list[np.ndarray]], row_labels: list[str], col_labels: list[str], title: str,
                  out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = len(tiles), len(tiles[0])
    fig, axes = plt.subplots(rows, cols, figsize=(1.6 * cols + 0.9, 1.6 * rows + 0.5), squeeze=False)
    for r in range(rows):
        for c in range(cols):
            ax = axes[r][c]
            ax.imshow(tiles[r][c], interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(col_labels[c], fontsize=8)
            if c == 0:
                ax.set_ylabel(row_labels[r], fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def make_preview(config: PreviewConfig, out: Path | str = "preview.png", video: Path | str | None = None) -> Path:
    """Fly the preview flight, write the contact sheet PNG to `out` (and the video to `video`); return `out`.

    `video` ends in .mp4 or .gif and shows every frame under the first row's weather.
    """
    from causalnav.sim.env import CausalNavEnv
    from causalnav.weather import frame_rng, make_weather

    out = Path(out)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"--out {str(out)!r} must end in .png")
    video_path = Path(video) if video is not None else None
    if video_path is not None and video_path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ConfigError(f"--video {str(video_path)!r} must end in one of {VIDEO_SUFFIXES}")
    names = weather_rows(config.weather, config.all_weathers)
    from causalnav.sim.registry import TILE_SIZE

    env = CausalNavEnv(world=config.world, image_size=config.image_size, world_kwargs={"tile_size": TILE_SIZE})
    try:
        _, info = env.reset(seed=config.seed)
        frames = fly_preview(env, config.steps, config.speed)
    finally:
        env.close()
    picks = np.unique(np.linspace(0, len(frames) - 1, config.columns).round().astype(int))
    weathers = [make_weather(n) for n in names]

    def seen(weather_index: int, step: int) -> np.ndarray:
        f = frames[step]
        return weathers[weather_index].apply(f.rgb, f.depth, frame_rng(config.seed, step))

    tiles = [[seen(w, int(i)) for i in picks] for w in range(len(names))]
    title = f"{config.world} world {info['world_seed']} (seed {config.seed}), {config.speed:g} m/s"
    out.parent.mkdir(parents=True, exist_ok=True)
    _sheet_figure(tiles, names, [f"t = {i / 20:.1f} s" for i in picks], title, out)
    if video_path is not None:
        import imageio.v2 as imageio

        video_path.parent.mkdir(parents=True, exist_ok=True)
        clip = [seen(0, i) for i in range(len(frames))]
        if video_path.suffix.lower() == ".gif":
            imageio.mimsave(video_path, clip, duration=50, loop=0)
        else:
            imageio.mimsave(video_path, clip, fps=20, macro_block_size=16)
    return out
