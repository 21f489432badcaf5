"""Vectorised drawing helpers shared by the particle weathers (rain streaks, drops, snow flakes).

Everything here works on whole arrays of particles at once: no Python loop per particle.
"""

from __future__ import annotations

import numpy as np


def splat(
    xs: np.ndarray,
    ys: np.ndarray,
    weights: np.ndarray,
    depth: np.ndarray,
    particle_depth: np.ndarray | float,
) -> np.ndarray:
    """Accumulate weighted points into an (H, W) float32 layer, hidden behind nearer scenery.

    Args:
        xs, ys: pixel coordinates (any matching shapes, float; column and row, 0 = left/top).
        weights: opacity each point adds, broadcastable to ``xs``.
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


def stamp(
    xs: np.ndarray,
    ys: np.ndarray,
    sprite: np.ndarray,
    depth: np.ndarray,
    particle_depth: float,
) -> np.ndarray:
    """Draw one sprite (kh, kw) centred at each of the points (N,) into an (H, W) float32 layer.

    Every sprite pixel is hidden where the scene is nearer than ``particle_depth`` metres.
    """
    kh, kw = sprite.shape
    oy = np.arange(kh) - kh // 2
    ox = np.arange(kw) - kw // 2
    cx = np.floor(xs)[:, None, None]
    cy = np.floor(ys)[:, None, None]
    px = np.broadcast_to(cx + ox[None, None, :], (len(xs), kh, kw))
    py = np.broadcast_to(cy + oy[None, :, None], (len(xs), kh, kw))
    return splat(px, py, sprite[None], depth, particle_depth)


def blend_sparse(
    img: np.ndarray, colour: np.ndarray | tuple[float, ...], alpha: np.ndarray
) -> None:
    """In place: ``img += (colour - img) * alpha`` where ``alpha`` (H, W) in [0, 1] is non-zero.

    ``img`` is float32 (H, W, 3); only the covered pixels are touched (a particle layer covers
    a small part of the frame, so this is several times cheaper than a full-frame blend).
    """
    if not img.flags.c_contiguous:  # reshape would copy, and the writes would be lost
        raise ValueError("blend_sparse needs a C-contiguous image")
    flat = img.reshape(-1, 3)
    idx = np.flatnonzero(alpha)
    a = alpha.ravel()[idx][:, None]
    flat[idx] += (np.asarray(colour, dtype=np.float32) - flat[idx]) * a
