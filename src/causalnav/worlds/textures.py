"""Procedural, seamlessly tiling RGB textures made from a seed (no downloaded assets).

All textures are ``uint8 (S, S, 3)`` arrays built from periodic value noise, so they tile
without seams when a material repeats them. Large-scale colour drift across one tile lets
objects that sample different texture offsets get different tints from a single material.
A world seed selects one of :data:`TEXTURE_VARIANTS` variants of each texture; results are
cached in memory per ``(name, variant, size)``. The same arguments always give the same bytes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

Palette = Sequence[Sequence[float]]


def periodic_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """``(size, size)`` float in [0, 1]: smooth value noise with ``cells`` lattice cells per tile.

    The lattice wraps around, so the result tiles seamlessly. ``size`` must be a multiple of
    ``cells``.
    """
    lattice = rng.random((cells, cells))
    step = size // cells
    t = (np.arange(size) % step) / step
    t = t * t * (3.0 - 2.0 * t)  # smoothstep
    i0 = np.arange(size) // step
    i1 = (i0 + 1) % cells
    cols = lattice[:, i0] * (1 - t) + lattice[:, i1] * t  # (cells, size): along u first
    return cols[i0] * (1 - t)[:, None] + cols[i1] * t[:, None]


def fbm(rng: np.random.Generator, size: int, base_cells: int = 4, octaves: int = 5) -> np.ndarray:
    """``(size, size)`` fractal noise in [0, 1] (sum of octaves, each half the amplitude)."""
    total = np.zeros((size, size))
    amp, norm, cells = 1.0, 0.0, base_cells
    for _ in range(octaves):
        if cells > size:
            break
        total += amp * periodic_noise(rng, size, cells)
        norm += amp
        amp *= 0.5
        cells *= 2
    return total / norm


def _ramp(values: np.ndarray, palette: Palette) -> np.ndarray:
    """Map ``values`` in [0, 1] ``(S, S)`` through a colour ramp ``(K, 3)`` -> ``(S, S, 3)``.

    Uses a 256-entry lookup table (values are quantised to 1/255).
    """
    pal = np.asarray(palette, dtype=np.float64)
    x = np.linspace(0.0, 1.0, 256) * (len(pal) - 1)
    i = np.minimum(x.astype(int), len(pal) - 2)
    f = (x - i)[:, None]
    lut = pal[i] * (1 - f) + pal[i + 1] * f
    return lut[(np.clip(values, 0.0, 1.0) * 255.0 + 0.5).astype(np.intp)]


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8)


def _stretch(n: np.ndarray) -> np.ndarray:
    lo, hi = n.min(), n.max()
    return (n - lo) / max(hi - lo, 1e-9)


def _make(rng: np.random.Generator, size: int, palette: Palette, tint: Palette,
          base_cells: int = 4, detail: float = 0.7, grain: float = 0.12) -> np.ndarray:
    """Generic organic texture: fbm detail through ``palette``, a low-frequency tint drift and
    per-pixel grain."""
    detail_n = _stretch(fbm(rng, size, base_cells * 4, 4))
    drift = _stretch(periodic_noise(rng, size, max(2, base_cells // 2)))
    rgb = _ramp(detail_n * detail + (1 - detail) * 0.5, palette)
    rgb = rgb * _ramp(drift, tint)
    rgb = rgb * (1.0 + grain * (rng.random((size, size, 1)) - 0.5))
    return rgb


def _stripes(rng: np.random.Generator, size: int, count: int, axis: int,
             depth: float) -> np.ndarray:
    """Periodic horizontal (axis 0) or vertical (axis 1) darkening bands, ``(S, S)`` in [1-depth, 1]."""
    t = (np.arange(size) * count / size) % 1.0
    band = 1.0 - depth * (t > 0.88)
    return band[:, None] if axis == 0 else band[None, :]


def _grass(rng: np.random.Generator, size: int) -> np.ndarray:
    rgb = _make(rng, size, [(0.16, 0.26, 0.08), (0.28, 0.42, 0.14), (0.42, 0.52, 0.2)],
                [(0.85, 0.8, 0.7), (1.0, 1.0, 1.0), (1.05, 1.0, 0.8)], base_cells=4, grain=0.35)
    return rgb


def _speckle(rng: np.random.Generator, size: int, rate: float, strength: float) -> np.ndarray:
    """``(S, S, 1)`` multiplicative speckle: sparse 2x2 dots darker or lighter by ``strength``."""
    dots = (rng.random((size // 2, size // 2)) < rate) * rng.uniform(-1.0, 1.0, (size // 2, size // 2))
    dots = np.repeat(np.repeat(dots, 2, axis=0), 2, axis=1)
    return (1.0 + strength * dots)[..., None]


def _forest_floor(rng: np.random.Generator, size: int) -> np.ndarray:
    litter = _make(rng, size, [(0.17, 0.11, 0.06), (0.32, 0.21, 0.11), (0.48, 0.35, 0.2)],
                   [(0.8, 0.75, 0.7), (1.0, 1.0, 1.0)], base_cells=8, detail=0.85, grain=0.5)
    needles = _stretch(periodic_noise(rng, size, 64))
    litter = litter * (0.8 + 0.4 * needles)[..., None] * _speckle(rng, size, 0.06, 0.5)
    moss = _grass(rng, size)
    mask = _stretch(fbm(rng, size, 4, 4))[..., None]
    mask = np.clip((mask - 0.5) * 4.0, 0.0, 1.0)
    return litter * (1 - mask) + moss * mask


def _bark(rng: np.random.Generator, size: int, palette: Palette) -> np.ndarray:
    streaks = _stretch(periodic_noise(rng, size, 16))  # vertical furrows: noise along u only
    streaks = np.repeat(streaks[:1], size, axis=0) * 0.6 + 0.4 * _stretch(fbm(rng, size, 8, 4))
    rgb = _ramp(streaks, palette)
    return rgb * (1.0 + 0.25 * (rng.random((size, size, 1)) - 0.5))


def _foliage(rng: np.random.Generator, size: int, palette: Palette, tint: Palette) -> np.ndarray:
    leaves = _stretch(fbm(rng, size, 16, 3))
    clumps = _stretch(periodic_noise(rng, size, 8))
    rgb = _ramp(leaves * 0.7 + clumps * 0.3, palette)
    rgb = rgb * _ramp(_stretch(periodic_noise(rng, size, 2)), tint)
    return rgb * (1.0 + 0.4 * (rng.random((size, size, 1)) - 0.5))


def _rock(rng: np.random.Generator, size: int, palette: Palette) -> np.ndarray:
    return _make(rng, size, palette, [(0.8, 0.8, 0.8), (1.05, 1.05, 1.0)], base_cells=4,
                 grain=0.3)


def _asphalt(rng: np.random.Generator, size: int) -> np.ndarray:
    rgb = _make(rng, size, [(0.16, 0.16, 0.17), (0.26, 0.26, 0.27), (0.33, 0.33, 0.34)],
                [(0.9, 0.9, 0.9), (1.05, 1.05, 1.05)], base_cells=4, grain=0.5)
    cracks = _stretch(fbm(rng, size, 8, 3))
    return rgb * (1.0 - 0.35 * (np.abs(cracks - 0.5) < 0.012))[..., None]


def _concrete(rng: np.random.Generator, size: int) -> np.ndarray:
    rgb = _make(rng, size, [(0.55, 0.54, 0.5), (0.68, 0.67, 0.63), (0.75, 0.74, 0.7)],
                [(0.92, 0.92, 0.9), (1.05, 1.05, 1.02)], base_cells=4, grain=0.2)
    return rgb * _stripes(rng, size, 2, 0, 0.25)[..., None] * _stripes(rng, size, 2, 1, 0.25)[..., None]


def _swatches(rng: np.random.Generator, size: int, palette: Palette, axis: int = 1,
              count: int = 8, jitter: float = 0.06) -> np.ndarray:
    """``(S, S, 3)``: ``count`` bands of constant colour across ``axis`` (1 = along u, columns;
    0 = along v, rows), each a palette colour with a small random shade.

    An object whose texture coordinates stay inside one band (tiny scale along ``axis``) gets
    one clean colour; objects with different offsets get different colours.
    """
    pal = np.asarray(palette, dtype=np.float64)
    colours = pal[rng.integers(0, len(pal), count)] * rng.uniform(1 - jitter, 1 + jitter, (count, 3))
    band = (np.arange(size) * count) // size
    rgb = colours[band]  # (S, 3)
    return np.broadcast_to(rgb[None, :, :] if axis == 1 else rgb[:, None, :], (size, size, 3)).copy()


def _siding(rng: np.random.Generator, size: int) -> np.ndarray:
    paint = [(0.95, 0.93, 0.86), (0.85, 0.78, 0.6), (0.55, 0.66, 0.78), (0.93, 0.87, 0.55),
             (0.62, 0.7, 0.6), (0.8, 0.8, 0.82), (0.7, 0.6, 0.5), (0.9, 0.75, 0.7)]
    base = _swatches(rng, size, paint)
    detail = 0.93 + 0.07 * _stretch(fbm(rng, size, 16, 3))
    return base * detail[..., None] * _stripes(rng, size, 16, 0, 0.22)[..., None]


def _brick(rng: np.random.Generator, size: int) -> np.ndarray:
    rows, cols = 16, 8
    y, x = np.mgrid[0:size, 0:size] / size
    row = np.floor(y * rows)
    xs = x * cols + 0.5 * (row % 2)
    mortar = ((y * rows) % 1.0 < 0.12) | (xs % 1.0 < 0.06)
    brick_id = (row * cols + np.floor(xs) % cols).astype(int)
    tone = rng.uniform(0.75, 1.1, size=rows * cols + cols)[brick_id]
    base = np.array([0.55, 0.24, 0.17]) * tone[..., None]
    rgb = np.where(mortar[..., None], np.array([0.7, 0.68, 0.64]), base)
    return rgb * (0.9 + 0.2 * _stretch(fbm(rng, size, 16, 3)))[..., None]


def _shingles(rng: np.random.Generator, size: int, palette: Palette) -> np.ndarray:
    base = _swatches(rng, size, palette, jitter=0.1)
    grain = 0.8 + 0.4 * _stretch(fbm(rng, size, 16, 3))
    rows = (np.arange(size) * 24) // size
    shift = (rng.random(24)[rows] * size).astype(int)  # staggered tabs per row
    tabs = ((np.arange(size)[None, :] + shift[:, None]) % (size // 12)) < 2
    rgb = base * grain[..., None] * _stripes(rng, size, 24, 0, 0.35)[..., None]
    return rgb * (1.0 - 0.3 * tabs[..., None])


def _paint(rng: np.random.Generator, size: int, palette: Palette) -> np.ndarray:
    return _swatches(rng, size, palette, jitter=0.04) * (0.96 + 0.04 * rng.random((size, size, 1)))


def _boards(rng: np.random.Generator, size: int, palette: Palette) -> np.ndarray:
    """Vertical boards (gaps along u) whose colour changes in bands along v."""
    base = _swatches(rng, size, palette, axis=0, jitter=0.05)
    streaks = _stretch(periodic_noise(rng, size, 32))
    grain = 0.85 + 0.15 * np.repeat(streaks[:1], size, axis=0)
    gaps = ((np.arange(size) * 16) % size) < max(1, size // 64)
    return base * grain[..., None] * (1.0 - 0.45 * gaps)[None, :, None]


def _plain(rng: np.random.Generator, size: int, palette: Palette, grain: float = 0.15) -> np.ndarray:
    return _make(rng, size, palette, [(0.9, 0.9, 0.9), (1.05, 1.05, 1.05)], grain=grain)


TEXTURES: dict[str, Callable[[np.random.Generator, int], np.ndarray]] = {
    "grass": _grass,
    "forest_floor": _forest_floor,
    "redwood_bark": lambda r, s: _bark(r, s, [(0.22, 0.09, 0.05), (0.42, 0.19, 0.1), (0.58, 0.3, 0.17)]),
    "bark": lambda r, s: _bark(r, s, [(0.16, 0.12, 0.09), (0.3, 0.24, 0.18), (0.45, 0.4, 0.33)]),
    "conifer": lambda r, s: _foliage(r, s, [(0.03, 0.12, 0.06), (0.08, 0.25, 0.1), (0.16, 0.35, 0.14)],
                                     [(0.75, 0.85, 0.8), (1.0, 1.0, 1.0), (1.2, 1.1, 0.85)]),
    "leaves": lambda r, s: _foliage(r, s, [(0.1, 0.25, 0.05), (0.25, 0.45, 0.1), (0.45, 0.62, 0.18)],
                                    [(0.7, 0.85, 0.7), (1.0, 1.0, 1.0), (1.35, 1.15, 0.6), (1.5, 1.0, 0.45)]),
    "red_leaves": lambda r, s: _foliage(r, s, [(0.3, 0.04, 0.03), (0.6, 0.1, 0.06), (0.8, 0.25, 0.1)],
                                        [(0.8, 0.8, 0.9), (1.0, 1.0, 1.0), (1.1, 1.3, 1.0)]),
    "rock": lambda r, s: _rock(r, s, [(0.3, 0.3, 0.29), (0.47, 0.46, 0.43), (0.6, 0.6, 0.57)]),
    "red_rock": lambda r, s: _rock(r, s, [(0.42, 0.15, 0.09), (0.62, 0.28, 0.16), (0.75, 0.42, 0.28)]),
    "asphalt": _asphalt,
    "concrete": _concrete,
    "siding": _siding,
    "brick": _brick,
    "roof": lambda r, s: _shingles(r, s, [(0.16, 0.16, 0.17), (0.3, 0.26, 0.22), (0.4, 0.36, 0.3),
                                          (0.22, 0.26, 0.3), (0.3, 0.3, 0.3)]),
    "red_roof": lambda r, s: _shingles(r, s, [(0.5, 0.14, 0.08), (0.65, 0.24, 0.12), (0.72, 0.34, 0.2)]),
    "car_paint": lambda r, s: _paint(r, s, [(0.9, 0.9, 0.92), (0.1, 0.1, 0.12), (0.2, 0.3, 0.6),
                                            (0.6, 0.62, 0.65), (0.15, 0.35, 0.2), (0.75, 0.7, 0.55),
                                            (0.35, 0.36, 0.4), (0.85, 0.8, 0.3)]),
    "red_paint": lambda r, s: _paint(r, s, [(0.55, 0.03, 0.03), (0.8, 0.08, 0.06), (0.7, 0.15, 0.1),
                                            (0.62, 0.05, 0.12)]),
    "glass": lambda r, s: _plain(r, s, [(0.08, 0.1, 0.14), (0.2, 0.26, 0.34), (0.35, 0.42, 0.5)]),
    "wood": lambda r, s: _boards(r, s, [(0.45, 0.3, 0.17), (0.6, 0.45, 0.28), (0.9, 0.88, 0.84),
                                        (0.5, 0.5, 0.48), (0.35, 0.22, 0.14)]),
    "metal": lambda r, s: _plain(r, s, [(0.25, 0.26, 0.28), (0.4, 0.41, 0.43), (0.55, 0.56, 0.58)]),
    "rubber": lambda r, s: _plain(r, s, [(0.04, 0.04, 0.04), (0.09, 0.09, 0.09), (0.13, 0.13, 0.13)]),
}


#: Texture variants: a world uses variant ``seed % TEXTURE_VARIANTS`` of each texture, so a
#: process that builds many worlds generates each texture at most this many times.
TEXTURE_VARIANTS = 16


@lru_cache(maxsize=256)
def _cached(name: str, variant: int, size: int) -> bytes:
    rng = np.random.default_rng([variant, 7, sum(ord(c) * (i + 1) for i, c in enumerate(name))])
    return _to_uint8(TEXTURES[name](rng, size)).tobytes()


def make_texture(name: str, seed: int, size: int) -> np.ndarray:
    """``uint8 (size, size, 3)`` texture ``name`` (a key of :data:`TEXTURES`) for world ``seed``."""
    return np.frombuffer(texture_bytes(name, seed, size), dtype=np.uint8).reshape(size, size, 3)


def texture_bytes(name: str, seed: int, size: int) -> bytes:
    """The raw RGB bytes of :func:`make_texture` (row-major, what ``MjsTexture.data`` takes)."""
    return _cached(name, seed % TEXTURE_VARIANTS, size)
