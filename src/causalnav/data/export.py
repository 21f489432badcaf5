"""`causalnav data export`: a video of one episode for a person to look at.

Each frame is the recorded image, upscaled, with the target (red square, distance in metres)
and the next ``horizon`` recorded positions (the path the expert is about to fly, yellow)
projected through the pinhole camera, plus a top-down inset (whole path grey, flown part white,
drone red, target square). World points are projected with the camera pose made from the stored
drone pose and the camera settings in the episode attrs (``camera``: ``fovy_deg``, ``pos`` and
``quat`` (w x y z) in the body frame; MuJoCo convention: the camera looks along its -z axis with
+y up).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.data.reader import open_dataset
from causalnav.data.schema import IMAGE, MARKERS, POSITION, QUATERNION, TARGET
from causalnav.errors import ConfigError
from causalnav.geometry import camera_intrinsics, camera_pose, project

VIDEO_SUFFIXES = (".mp4", ".gif")
PATH_COLOR = (255, 220, 0)
TARGET_COLOR = (255, 40, 40)
MARKER_COLOR = (0, 200, 255)


@dataclass(frozen=True)
class ExportConfig:
    """``path``: dataset folder; ``episode``: slot; ``out``: ``.mp4`` or ``.gif``; ``fps``:
    frames per second (None: the episode's control rate, real time); ``scale``: integer upscale (0: to about 384 px); ``horizon``: future
    records drawn; ``inset``: draw the top-down map."""

    path: Path
    episode: int
    out: Path
    fps: float | None = None
    scale: int = 0
    horizon: int = 40
    inset: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        object.__setattr__(self, "out", Path(self.out))
        if self.out.suffix.lower() not in VIDEO_SUFFIXES:
            raise ConfigError(f"out={str(self.out)!r}; give a file ending in {' or '.join(VIDEO_SUFFIXES)}")
        if self.fps is not None and not self.fps > 0:
            raise ConfigError(f"fps={self.fps!r}; use a positive frame rate, e.g. 20")
        if self.scale < 0 or self.horizon < 0:
            raise ConfigError(f"scale={self.scale}, horizon={self.horizon}; use values >= 0")


def project_points(points: np.ndarray, position: np.ndarray, quaternion: np.ndarray,
                   camera: dict[str, Any], size: int) -> np.ndarray:
    """Pixel coordinates ``(N, 2)`` (column u, row v) of world ``points (N, 3)`` seen by the
    camera of a drone at ``position (3,)`` / ``quaternion (4,)``; NaN behind the camera."""
    q = np.asarray(quaternion, dtype=np.float64)
    pos, rot = camera_pose(position, q / np.linalg.norm(q), camera["pos"], camera["quat"])
    return project(points, pos, rot, camera_intrinsics(size, float(camera["fovy_deg"])), min_depth=1e-3)


def _inset(position: np.ndarray, i: int, target: np.ndarray, side: int) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (side, side), (20, 20, 20))
    draw = ImageDraw.Draw(img)
    pts = position[:, :2]
    tgt = target[:, :2][np.isfinite(target[:, :2]).all(axis=1)]
    allp = np.concatenate([pts, tgt]) if len(tgt) else pts
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = max(float((hi - lo).max()), 1.0) * 1.1
    mid = (lo + hi) / 2

    def px(p: np.ndarray) -> list[tuple[float, float]]:
        q = (p - mid) / span * (side - 4)
        return [(side / 2 + a, side / 2 - b) for a, b in q]  # north (world +y) up

    draw.line(px(pts), fill=(110, 110, 110), width=1)
    draw.line(px(pts[: i + 1]) if i > 0 else px(pts[:2]), fill=(255, 255, 255), width=1)
    if np.isfinite(target[i]).all():
        (tx, ty), = px(target[i : i + 1, :2])
        draw.rectangle([tx - 2, ty - 2, tx + 2, ty + 2], outline=TARGET_COLOR)
    (dx, dy), = px(pts[i : i + 1])
    draw.ellipse([dx - 2, dy - 2, dx + 2, dy + 2], fill=TARGET_COLOR)
    draw.rectangle([0, 0, side - 1, side - 1], outline=(200, 200, 200))
    return np.asarray(img)


def render_frames(arrays: dict[str, np.ndarray], camera: dict[str, Any], scale: int,
                  horizon: int, inset: bool = True, rate_hz: float = 20.0) -> np.ndarray:
    """Annotated frames ``uint8 (T, S, S, 3)`` (S = H * scale) of one episode's arrays recorded at
    ``rate_hz``; ``camera`` holds ``fovy_deg``, ``pos`` (3,) and ``quat`` (4,) in the body frame."""
    from PIL import Image, ImageDraw

    images, position = arrays[IMAGE], arrays[POSITION]
    quat, target, markers = arrays[QUATERNION], arrays[TARGET], arrays[MARKERS]
    size = images.shape[1]
    scale = scale or max(1, round(384 / size))
    side = size * scale
    out = np.empty((len(images), side, side, 3), dtype=np.uint8)
    for i in range(len(images)):
        img = Image.fromarray(images[i]).resize((side, side), Image.Resampling.NEAREST)
        draw = ImageDraw.Draw(img)
        future = position[i + 1 : i + 1 + horizon]
        if len(future) >= 2:
            uv = project_points(future, position[i], quat[i], camera, size) * scale
            seg = [tuple(p) for p in uv if np.isfinite(p).all()]
            if len(seg) >= 2:
                draw.line(seg, fill=PATH_COLOR, width=max(1, side // 128))
        for m in markers[i]:
            if np.isfinite(m).all():
                (u, v), = project_points(m[None], position[i], quat[i], camera, size) * scale
                if np.isfinite(u):
                    draw.line([(u - 4, v), (u + 4, v)], fill=MARKER_COLOR)
                    draw.line([(u, v - 4), (u, v + 4)], fill=MARKER_COLOR)
        if np.isfinite(target[i]).all():
            (u, v), = project_points(target[i][None], position[i], quat[i], camera, size) * scale
            if np.isfinite(u):
                r = max(4, side // 40)
                draw.rectangle([u - r, v - r, u + r, v + r], outline=TARGET_COLOR, width=2)
                dist = float(np.linalg.norm(target[i] - position[i]))
                draw.text((u + r + 2, v - r), f"{dist:.1f} m", fill=TARGET_COLOR)
        draw.text((4, 4), f"t={i / rate_hz:5.2f}s", fill=(255, 255, 255))
        frame = np.asarray(img).copy()
        small = side // 4
        if inset and small >= 16:
            frame[side - small :, side - small :] = _inset(position, i, target, small)
        out[i] = frame
    return out


def write_video(frames: np.ndarray, out: Path, fps: float) -> Path:
    """Write ``uint8 (T, H, W, 3)`` frames to ``out`` (.mp4 via ffmpeg/libx264, .gif via Pillow)."""
    import imageio.v2 as iio

    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        iio.mimsave(out, list(frames), duration=1000.0 / fps, loop=0)
    else:
        with iio.get_writer(out, fps=fps, codec="libx264", quality=8, macro_block_size=8,
                            ffmpeg_log_level="error") as writer:
            for frame in frames:
                writer.append_data(frame)
    return out


def export_episode(config: ExportConfig) -> Path:
    """Render and write the video of ``config.episode``; return the file written."""
    ds = open_dataset(config.path)
    entry = ds.entry(config.episode)
    names = (IMAGE, POSITION, QUATERNION, TARGET, MARKERS)
    arrays = {n: ds.read(entry.slot, n) for n in names}
    attrs = ds.attrs(entry.slot)
    camera = attrs.get("camera")
    if not camera:
        from causalnav.sim.drone import camera_settings

        camera = camera_settings()  # datasets that predate the attribute used the default camera
    rate = float(attrs["control_rate_hz"])
    frames = render_frames(arrays, camera, config.scale, config.horizon, config.inset, rate)
    return write_video(frames, config.out, config.fps or rate)

