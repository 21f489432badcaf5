"""Vectorised drawing helpers shared by the particle weathers (rain streaks, snow flakes).

Everything here works on whole arrays of particles at once: no Python loop per particle.
"""

from __future__ import annotations

import numpy as np


def splat(
    xs: np.ndarray,
    ys: np.ndarray,
    weights: np.ndarray,
    depth: np.ndarray,
    particle_depth: np.ndarray,
) -> np.ndarray:
    """Accumulate weighted points into an (H, W) float32 layer, hidden behind nearer scenery.

    Args:
        xs, ys: pixel coordinates (any matching shapes, float; column and row, 0 = left/top).
        weights: opacity each point adds, same shape as ``xs``.
        depth: scene depth (H, W) metres; a point is drawn only where the scene is farther
            than the point itself.
        particle_depth: distance of each point from the camera in metres (broadcast to ``xs``).

    Returns:
        float32 (H, W) sum of the visible weights (not clipped).
    """
    h, w = depth.shape
    xi = np.floor(xs).astype(np.intp).ravel()
    yi = np.floor(ys).astype(np.intp).ravel()
    wt = np.broadcast_to(weights, xs.shape).ravel()
    zp = np.broadcast_to(particle_depth, xs.shape).ravel()
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    flat = yi[inside] * w + xi[inside]
    visible = depth.ravel()[flat] > zp[inside]
    layer = np.bincount(flat[visible], weights=wt[inside][visible], minlength=h * w)
    return layer.reshape(h, w).astype(np.float32)


def blend_towards(
    img: np.ndarray, colour: np.ndarray | tuple[float, ...], alpha: np.ndarray
) -> None:
    """In place: ``img += (colour - img) * alpha`` for float32 img (H, W, 3), alpha (H, W) in [0, 1]."""
    c = np.asarray(colour, dtype=np.float32)
    a = alpha[..., None]
    img += (c - img) * a
