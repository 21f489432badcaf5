"""Can a network see the target? The target cube's size in pixels over a dataset's frames.

The static target is a 0.5 m cube (``MarkerConfig.target_size``) seen by a 90 degree camera: 15
to 25 m away it spans about 0.8 to 1.4 px at 64 px. A network cannot localise at the start of a
flight what covers less than a pixel. :func:`target_pixels` re-renders recorded frames from
their stored simulator state (:class:`~causalnav.analysis.rerender.Rerenderer`, with the exact
segmentation mask of the cube) and counts the cube's pixels: at each episode's first frame and
over every ``stride``-th frame, beside the camera distance to the cube.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from causalnav.errors import ConfigError

if TYPE_CHECKING:
    from causalnav.data.reader import Dataset

__all__ = ["TargetPixels", "target_pixels"]


@dataclass(frozen=True)
class TargetPixels:
    """Target mask sizes of one dataset.

    Attributes:
        image_size: the frames' side, px.
        first: ``int64 (E,)`` mask pixels at each episode's first frame.
        first_distance: ``float64 (E,)`` drone-to-target distance at that frame, m.
        pixels: ``int64 (N,)`` mask pixels of every sampled frame (every ``stride``-th record).
        distance: ``float64 (N,)`` drone-to-target distance of those frames, m.
    """

    image_size: int
    first: NDArray[np.int64]
    first_distance: NDArray[np.float64]
    pixels: NDArray[np.int64]
    distance: NDArray[np.float64]

    def summary(self, min_pixels: int = 3) -> dict[str, Any]:
        """Medians and quantiles, and the share of first frames with at least ``min_pixels``."""
        def q(a: NDArray[Any], p: float) -> float:
            return float(np.quantile(a, p)) if len(a) else float("nan")

        return {
            "image_size": self.image_size, "episodes": len(self.first), "frames": len(self.pixels),
            "first_median_px": q(self.first, 0.5), "first_p10_px": q(self.first, 0.1),
            "first_p90_px": q(self.first, 0.9),
            f"first_share_ge_{min_pixels}px": float(np.mean(self.first >= min_pixels)) if len(self.first) else float("nan"),
            "first_median_distance_m": q(self.first_distance, 0.5),
            "frames_median_px": q(self.pixels, 0.5), "frames_share_visible": float(np.mean(self.pixels > 0))
            if len(self.pixels) else float("nan"),
        }


def target_pixels(dataset: Dataset, *, stride: int = 10, episodes: int | None = None) -> TargetPixels:
    """Re-render every ``stride``-th record (and the first) of the first ``episodes`` episodes
    (all when None) and count the target cube's mask pixels."""
    from causalnav.analysis.rerender import Rerenderer

    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ConfigError(f"stride={stride!r}; give a positive number of records")
    entries = dataset.entries if episodes is None else dataset.entries[:episodes]
    first, first_d, pixels, dist = [], [], [], []
    with Rerenderer(dataset) as rr:
        for entry in entries:
            records = np.arange(0, entry.length, stride)
            frames = rr.render(entry.slot, records)
            counts = frames.target_mask.reshape(len(records), -1).sum(axis=1).astype(np.int64)
            target = dataset.read(entry.slot, "target")[records]
            position = dataset.read(entry.slot, "position")[records]
            d = np.linalg.norm(target - position, axis=1)
            first.append(counts[0])
            first_d.append(d[0])
            pixels.append(counts)
            dist.append(d)
    return TargetPixels(
        image_size=int(dataset.image_size[0]), first=np.asarray(first, np.int64),
        first_distance=np.asarray(first_d, np.float64),
        pixels=np.concatenate(pixels) if pixels else np.zeros(0, np.int64),
        distance=np.concatenate(dist) if dist else np.zeros(0, np.float64))
