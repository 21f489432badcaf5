"""``causalnav explain``: where each trained run looks during one recorded flight.

For episode ``K`` of a dataset (or of the ``flights/`` folder that ``causalnav evaluate --video``
writes), every run's saliency map of every frame (:func:`causalnav.analysis.saliency.saliency`,
VisualBackProp by default: it needs only the frame) and the direction the run outputs when fed
the episode's frames in order, hidden state carried from the zero state (the way it flies).
Written to ``OUT``::

    episode<K>-saliency.mp4   per frame: the recorded frame, then one column per run with its
                              map over the frame (labelled with the run); dots: where the
                              direction points 5 m ahead (white: the recorded flight's next
                              step, cyan: the run's output), projected through the camera
    episode<K>-figure.png     laid out like the paper's Figure 1: the input frames on top, then
                              one row per run, one column per chosen frame (N evenly spaced)
    episode<K>-maps.npz       maps float16 (R, T, H, W) in [0, 1], directions float32 (R, T, 3)
                              (heading frame: x forward, y left, z up), recorded float32 (T, 3),
                              runs/labels/models (R,), columns (N,) record indices, time_s (T,)
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError

if TYPE_CHECKING:
    from causalnav.models import Policy

__all__ = ["ExplainConfig", "ExplainResult", "chosen_frames", "explain", "figure_size"]

#: Side of one figure panel (inches) and the figure's resolution (dots per inch).
PANEL_IN, FIGURE_DPI = 1.6, 100
#: Space for the row labels (left) and the column titles (top), inches.
LABEL_IN, TITLE_IN = 1.3, 0.45
#: Height of the video's label strip, px.
HEADER_PX = 32
#: How far ahead a direction is projected for the video's dots, m.
LOOK_AHEAD_M = 5.0
RECORDED_COLOR, MODEL_COLOR = (255, 255, 255), (0, 230, 255)


@dataclass(frozen=True)
class ExplainConfig:
    """Settings of :func:`explain`.

    Attributes:
        runs: run folders (``runs/<task>-<world>/<model>/seed<k>``) or checkpoint files, >= 1.
        data: a dataset folder, or an evaluation cell's ``flights/`` folder.
        episode: the episode's slot (``causalnav data info`` lists them; a flights folder's
            slots are the trial numbers).
        out: folder for the video, the figure and the maps.
        frames: columns of the figure, evenly spaced over the flight (fewer if it is shorter).
        method: saliency method (``visual-backprop`` or ``integrated-gradients``).
        fps: video frame rate (None: the episode's control rate, real time).
        scale: integer upscale of the video's tiles (0: to about 256 px).
        alpha: weight of the map in the overlay, 0..1.
        batch_size: frames per saliency batch.
        progress: show progress bars.
    """

    runs: tuple[Path, ...]
    data: Path
    episode: int
    out: Path
    frames: int = 6
    method: str = "visual-backprop"
    fps: float | None = None
    scale: int = 0
    alpha: float = 0.6
    batch_size: int = 64
    progress: bool = True

    def __post_init__(self) -> None:
        from causalnav.analysis.saliency import SALIENCY_METHODS
        from causalnav.errors import unknown_name

        if isinstance(self.runs, (str, Path)):
            raise ConfigError("runs must be a tuple of run folders, e.g. (Path('runs/.../seed0'),)")
        object.__setattr__(self, "runs", tuple(Path(r) for r in self.runs))
        object.__setattr__(self, "data", Path(self.data))
        object.__setattr__(self, "out", Path(self.out))
        if not self.runs:
            raise ConfigError("give at least one run (--run runs/<task>-<world>/<model>/seed<k>)")
        for name in ("episode", "frames", "scale", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{name}={value!r}; use an integer")
        if self.frames < 1 or self.batch_size < 1 or self.scale < 0:
            raise ConfigError(f"frames={self.frames}, batch_size={self.batch_size}, "
                              f"scale={self.scale}: use frames >= 1, batch_size >= 1, scale >= 0")
        if self.method not in SALIENCY_METHODS:
            raise unknown_name("saliency method", self.method, SALIENCY_METHODS)
        if self.fps is not None and not self.fps > 0:
            raise ConfigError(f"fps={self.fps!r}; use a positive frame rate, e.g. 20")
        if not 0.0 <= self.alpha <= 1.0:
            raise ConfigError(f"alpha={self.alpha!r}; use a weight in [0, 1]")


@dataclass(frozen=True)
class ExplainResult:
    """What :func:`explain` wrote: ``video``, ``figure``, ``maps`` paths, the run ``labels``,
    the figure's ``columns`` (record indices) and ``length`` (frames of the episode)."""

    video: Path
    figure: Path
    maps: Path
    labels: tuple[str, ...]
    columns: tuple[int, ...]
    length: int


def chosen_frames(length: int, count: int) -> NDArray[np.int64]:
    """``count`` record indices evenly spaced over ``0..length-1`` (first and last included;
    fewer when the episode has fewer records)."""
    if length < 1:
        raise ConfigError("the episode has no record")
    return np.unique(np.linspace(0, length - 1, min(count, length)).round().astype(np.int64))


def figure_size(rows: int, columns: int) -> tuple[float, float]:
    """``(width, height)`` in inches of a figure of ``rows`` x ``columns`` panels; at
    :data:`FIGURE_DPI` the PNG is ``round(width * dpi)`` x ``round(height * dpi)`` pixels."""
    return LABEL_IN + columns * PANEL_IN, TITLE_IN + rows * PANEL_IN


def explain(config: ExplainConfig) -> ExplainResult:
    """Compute every run's maps and directions on episode ``config.episode`` and write the video,
    the figure and the maps (see the module docstring)."""
    from rich.progress import Progress

    from causalnav.analysis.saliency import saliency
    from causalnav.analysis.sources import (
        camera_of,
        check_image_sizes,
        episode_entry,
        load_runs,
        open_source,
        run_labels,
    )
    from causalnav.data.labels import direction_labels
    from causalnav.data.schema import IMAGE, POSITION, QUATERNION

    runs = load_runs(config.runs)
    labels = run_labels(runs)
    dataset = open_source(config.data)
    size = check_image_sizes(runs, dataset)
    entry = episode_entry(dataset, config.episode)
    attrs = dataset.attrs(entry.slot)
    images = dataset.read(entry.slot, IMAGE)
    position = dataset.read(entry.slot, POSITION)
    quaternion = dataset.read(entry.slot, QUATERNION)
    length, rate = len(images), float(attrs.get("control_rate_hz", 20.0))

    maps = np.empty((len(runs), length, size, size), np.float32)
    directions = np.empty((len(runs), length, 3), np.float32)
    with Progress(disable=not config.progress, transient=True) as progress:
        for r, (run, label) in enumerate(zip(runs, labels, strict=True)):
            task = progress.add_task(f"{config.method} {label}", total=length)
            for start in range(0, length, config.batch_size):
                stop = min(start + config.batch_size, length)
                maps[r, start:stop] = saliency(run.policy, images[start:stop], config.method)
                progress.advance(task, stop - start)
            directions[r] = flown_directions(run.policy, images, config.batch_size)
    labels_rec = direction_labels(position, quaternion)
    recorded = np.zeros((length, 3), np.float32)
    if labels_rec is not None:
        recorded[: length - 1] = labels_rec
        recorded[length - 1] = labels_rec[-1]

    config.out.mkdir(parents=True, exist_ok=True)
    stem = config.out / f"episode{entry.slot}"
    columns = chosen_frames(length, config.frames)
    models = [str(run.meta.get("model")) for run in runs]
    np.savez_compressed(
        f"{stem}-maps.npz", maps=maps.astype(np.float16), directions=directions,
        recorded=recorded, runs=np.array([str(run.path.parent) for run in runs]),
        labels=np.array(labels), models=np.array(models), columns=columns,
        time_s=(np.arange(length) / rate).astype(np.float32), method=np.array(config.method),
        dataset=np.array(str(dataset.root)), episode=np.array(entry.slot),
    )  # fmt: skip
    figure = write_figure(images, maps, columns, labels, rate, Path(f"{stem}-figure.png"),
                          config.alpha, title=f"{dataset.root.name} episode {entry.slot}: "
                          f"{config.method}")  # fmt: skip
    projector = _Projector(position, quaternion, camera_of(attrs), size)
    tiles = _video_frames(images, maps, directions, recorded, labels, projector, rate, config)
    video = write_stream(tiles, Path(f"{stem}-saliency.mp4"), config.fps or rate)
    (config.out / f"episode{entry.slot}-explain.json").write_text(json.dumps({
        "dataset": str(dataset.root), "episode": entry.slot, "length": length,
        "method": config.method, "runs": [str(run.path.parent) for run in runs],
        "labels": labels, "columns": columns.tolist(), "control_rate_hz": rate,
    }, indent=2) + "\n")  # fmt: skip
    return ExplainResult(video=video, figure=figure, maps=Path(f"{stem}-maps.npz"),
                         labels=tuple(labels), columns=tuple(int(c) for c in columns),
                         length=length)


def flown_directions(policy: Policy, images: NDArray[np.uint8], chunk: int = 64) -> NDArray[np.float32]:
    """Directions ``float32 (T, 3)`` the policy outputs on frames ``uint8 (T, H, W, 3)`` fed in
    order from the zero state, the hidden state carried (one control step per frame)."""
    import torch

    from causalnav.analysis.saliency import _eval_mode, as_image_batch

    out = np.empty((len(images), 3), np.float32)
    state = None
    with _eval_mode(policy), torch.no_grad():
        for start in range(0, len(images), chunk):
            frames = as_image_batch(policy, images[start : start + chunk])
            direction, state = policy(frames[None], state)
            out[start : start + len(frames)] = direction[0].float().cpu().numpy()
    return out


# -- the figure -------------------------------------------------------------------------------
def write_figure(images: NDArray[np.uint8], maps: NDArray[np.float32], columns: NDArray[np.int64],
                 labels: list[str], rate_hz: float, path: Path, alpha: float = 0.6,
                 title: str | None = None) -> Path:
    """The Figure-1 layout: row 0 the input frames ``images[columns]``, row ``1 + r`` run
    ``r``'s maps ``maps[r] (T, H, W)`` over them; columns titled with the time (s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from causalnav.analysis.saliency import overlay_saliency

    rows = 1 + len(labels)
    fig, axes = plt.subplots(rows, len(columns), figsize=figure_size(rows, len(columns)),
                             dpi=FIGURE_DPI, squeeze=False)  # fmt: skip
    width, height = figure_size(rows, len(columns))
    fig.subplots_adjust(left=LABEL_IN / width, right=0.995, bottom=0.005,
                        top=1.0 - TITLE_IN / height, wspace=0.04, hspace=0.04)  # fmt: skip
    shown = images[columns]
    panels = [shown] + [overlay_saliency(shown, maps[r][columns], alpha=alpha)
                        for r in range(len(labels))]  # fmt: skip
    for row, (name, pictures) in enumerate(zip(["input", *labels], panels, strict=True)):
        for col, picture in enumerate(pictures):
            ax = axes[row, col]
            ax.imshow(picture, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(f"t = {columns[col] / rate_hz:.2f} s", fontsize=9)
            if col == 0:
                ax.set_ylabel(name, fontsize=9, rotation=0, ha="right", va="center")
    if title:
        fig.suptitle(title, fontsize=9, x=0.01, ha="left", y=0.998, va="top")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path


# -- the video --------------------------------------------------------------------------------
class _Projector:
    """Pixel ``(u, v)`` of the point ``LOOK_AHEAD_M`` ahead of the drone along a heading-frame
    direction at record ``i`` (None when it is behind the camera or off the image)."""

    def __init__(self, position: NDArray[Any], quaternion: NDArray[Any], camera: dict[str, Any],
                 size: int) -> None:
        self.position, self.quaternion, self.camera, self.size = position, quaternion, camera, size

    def __call__(self, i: int, direction: NDArray[Any]) -> tuple[float, float] | None:
        from causalnav.data.export import project_points
        from causalnav.geometry import heading_to_world, quaternion_yaw

        norm = float(np.linalg.norm(direction))
        if not norm > 1e-6:
            return None
        yaw = quaternion_yaw(self.quaternion[i])
        ahead = self.position[i] + LOOK_AHEAD_M * heading_to_world(direction / norm, yaw)
        (u, v), = project_points(ahead[None], self.position[i], self.quaternion[i], self.camera,
                                 self.size)  # fmt: skip
        if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < self.size and 0 <= v < self.size):
            return None
        return float(u), float(v)


def _video_frames(images: NDArray[np.uint8], maps: NDArray[np.float32],
                  directions: NDArray[np.float32], recorded: NDArray[np.float32],
                  labels: list[str], projector: _Projector, rate_hz: float,
                  config: ExplainConfig) -> Iterator[NDArray[np.uint8]]:
    """Composed video frames ``uint8 (HEADER_PX + S, (1 + R) * S, 3)`` (padded to multiples of
    16 px), one per record, made lazily."""
    from PIL import Image, ImageDraw

    from causalnav.analysis.saliency import overlay_saliency

    size = images.shape[1]
    scale = config.scale or max(1, round(256 / size))
    side = size * scale
    height, width = _pad16(HEADER_PX + side), _pad16((1 + len(labels)) * side)
    overlays = [overlay_saliency(images, maps[r], alpha=config.alpha) for r in range(len(labels))]
    names = ["input", *labels]
    for i in range(len(images)):
        canvas = Image.new("RGB", (width, height), (16, 16, 16))
        draw = ImageDraw.Draw(canvas)
        tiles = [images[i]] + [overlay[i] for overlay in overlays]
        for col, (tile, name) in enumerate(zip(tiles, names, strict=True)):
            big = Image.fromarray(tile).resize((side, side), Image.Resampling.NEAREST)
            canvas.paste(big, (col * side, HEADER_PX))
            draw.text((col * side + 4, 10), name, fill=(235, 235, 235))
            direction = recorded[i] if col == 0 else directions[col - 1, i]
            colour = RECORDED_COLOR if col == 0 else MODEL_COLOR
            point = projector(i, direction)
            if point is not None:
                u, v = point[0] * scale + col * side, point[1] * scale + HEADER_PX
                r = max(2, side // 48)
                draw.ellipse([u - r, v - r, u + r, v + r], outline=colour, width=2)
        stamp = f"t={i / rate_hz:.2f}s"
        draw.rectangle([0, HEADER_PX, 8 + 6 * len(stamp), HEADER_PX + 14], fill=(0, 0, 0))
        draw.text((4, HEADER_PX + 2), stamp, fill=(255, 255, 255))
        yield np.asarray(canvas)


def _pad16(n: int) -> int:
    return -(-n // 16) * 16


def write_stream(frames: Iterator[NDArray[np.uint8]], out: Path, fps: float) -> Path:
    """Write frames ``uint8 (H, W, 3)`` one at a time to ``out`` (.mp4, ffmpeg/libx264, the
    settings of :func:`causalnav.data.export.write_video`), without holding them all."""
    import imageio.v2 as iio

    out.parent.mkdir(parents=True, exist_ok=True)
    with iio.get_writer(out, fps=fps, codec="libx264", quality=8, macro_block_size=8,
                        ffmpeg_log_level="error") as writer:  # fmt: skip
        for frame in frames:
            writer.append_data(frame)
    return out
