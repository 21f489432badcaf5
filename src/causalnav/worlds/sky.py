"""A procedural skybox: zenith-to-horizon gradient, a glow around the sun, and noise clouds.

MuJoCo takes a skybox as one ``(6 W, W, 3)`` image: six cube faces in OpenGL order
(+X, -X, +Y, -Y, +Z, -Z of OpenGL, whose +Y is the world's up and +Z the world's -y).
:func:`face_directions` gives the world-frame direction of every texel, so the sky is
defined as a function of direction and lands where the renderer looks it up.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from causalnav.worlds.textures import fbm


def face_directions(width: int) -> np.ndarray:
    """``(6, W, W, 3)`` unit world-frame directions of the texels of a MuJoCo skybox."""
    c = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")  # row -> t, column -> s
    one = np.ones_like(sc)
    gl = np.stack(
        [
            np.stack([one, -tc, -sc], -1),   # +X
            np.stack([-one, -tc, sc], -1),   # -X
            np.stack([sc, one, tc], -1),     # +Y (up)
            np.stack([sc, -one, -tc], -1),   # -Y (down)
            np.stack([sc, -tc, one], -1),    # +Z
            np.stack([-sc, -tc, -one], -1),  # -Z
        ]
    )
    world = np.stack([gl[..., 0], -gl[..., 2], gl[..., 1]], -1)
    return world / np.linalg.norm(world, axis=-1, keepdims=True)


def _sample_periodic(grid: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a tiling ``(S, S)`` grid at coordinates ``u, v`` in tiles."""
    size = grid.shape[0]
    x, y = u * size, v * size
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    x0, y0 = x0 % size, y0 % size
    x1, y1 = (x0 + 1) % size, (y0 + 1) % size
    top = grid[y0, x0] * (1 - fx) + grid[y0, x1] * fx
    bot = grid[y1, x0] * (1 - fx) + grid[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def sky_colour(directions: np.ndarray, seed: int, top: tuple[float, float, float],
               horizon: tuple[float, float, float], sun_dir: tuple[float, float, float],
               sun_colour: tuple[float, float, float], cloud_cover: float) -> np.ndarray:
    """RGB in [0, 1] ``(..., 3)`` of the sky seen along unit world ``directions (..., 3)``.

    Args:
        seed: world seed (cloud pattern).
        top, horizon: sky colours at the zenith and at the horizon, RGB in [0, 1].
        sun_dir: direction the sunlight travels (world frame); the glow sits opposite.
        sun_colour: RGB of the glow.
        cloud_cover: 0 (clear) .. 1 (overcast).
    """
    rng = np.random.default_rng([seed, 4242])
    d = np.asarray(directions, dtype=np.float64)
    z = d[..., 2]
    up = np.clip(z, 0.0, 1.0)[..., None]
    t_top, t_hor = np.asarray(top), np.asarray(horizon)
    rgb = t_hor + (t_top - t_hor) * (up**0.6)
    rgb[z < 0] = t_hor * 0.85  # beyond the ground plane's edge
    # glow around the sun (light travels along sun_dir; the sun is at -sun_dir)
    to_sun = -np.asarray(sun_dir) / np.linalg.norm(sun_dir)
    cosang = np.clip(d @ to_sun, 0.0, 1.0)[..., None]
    rgb = rgb + np.asarray(sun_colour) * (0.35 * cosang**24 + 0.9 * cosang**600)
    # clouds on a plane above the world, fading into the horizon haze
    grid = fbm(rng, 256, 4, 6)
    zz = np.maximum(z, 0.03)
    n = _sample_periodic(grid, d[..., 0] / zz * 0.35, d[..., 1] / zz * 0.35)
    dens = np.clip((n - (1.0 - cloud_cover) * 0.75 - 0.15) * 4.0, 0.0, 1.0)
    dens *= np.clip(z / 0.08, 0.0, 1.0)
    shade = (0.85 + 0.15 * np.clip((n - 0.5) * 3.0, -1.0, 1.0))[..., None]
    cloud = np.asarray([0.97, 0.97, 0.98]) * shade
    return np.clip(rgb * (1 - dens[..., None]) + cloud * dens[..., None], 0.0, 1.0)


@lru_cache(maxsize=64)
def _sky_bytes(seed: int, width: int, top: tuple[float, float, float],
               horizon: tuple[float, float, float], sun_dir: tuple[float, float, float],
               sun_colour: tuple[float, float, float], cloud_cover: float) -> bytes:
    rgb = sky_colour(face_directions(width), seed, top, horizon, sun_dir, sun_colour, cloud_cover)
    out = np.round(rgb * 255.0).astype(np.uint8)
    return out.reshape(6 * width, width, 3).tobytes()


def sky_bytes(seed: int, width: int, top: tuple[float, float, float],
              horizon: tuple[float, float, float], sun_dir: tuple[float, float, float],
              sun_colour: tuple[float, float, float], cloud_cover: float) -> bytes:
    """RGB bytes of a ``(6 width, width)`` MuJoCo skybox of :func:`sky_colour` (cached)."""
    return _sky_bytes(seed, width, tuple(top), tuple(horizon), tuple(sun_dir), tuple(sun_colour),
                      float(cloud_cover))
