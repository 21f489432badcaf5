"""Constant-direction baselines: what a pilot scores that ignores its camera.

A model's validation loss means little on its own: most records of a static-target flight head
straight for the target, so the constant direction "straight ahead" already scores a cosine of
about 0.9. The validation table puts every model beside the best such constant.

**The best constant under the cosine loss.** For unit labels ``y_1..y_n`` and any direction
``c != 0``, the mean cosine is ``(1/n) sum_i c.y_i / |c| = u.S / n`` with ``u = c/|c|`` and
``S = sum_i y_i``. By Cauchy-Schwarz ``u.S <= |S|`` with equality exactly for ``u = S/|S|``, so
the constant that maximises the mean cosine (minimises the loss) is the normalised sum of the
labels, and its mean cosine is ``|S|/n`` (when ``S = 0`` every direction scores 0). Labels that
are not unit are normalised first, as the cosine loss does; steps the loss leaves out (zero or
non-finite labels) are left out of the sum.

:func:`fit_constant` fits it on the training windows with the weights training gives them (a
record in k overlapping windows counts k times); the Lightning module scores it, and
:data:`STRAIGHT_AHEAD`, with the same loss on the same validation and test batches as the model.
"""

from __future__ import annotations

import numpy as np
import torch

from causalnav.training.losses import ZERO_LABEL_NORM

#: The heading-frame direction "straight ahead" (x forward, y left, z up).
STRAIGHT_AHEAD = (1.0, 0.0, 0.0)


def best_constant(label_sum: np.ndarray) -> np.ndarray:
    """The unit direction ``(3,)`` maximising the mean cosine to labels summing (as unit vectors)
    to ``label_sum``; :data:`STRAIGHT_AHEAD` when the sum is zero (then every direction ties)."""
    s = np.asarray(label_sum, dtype=np.float64)
    norm = float(np.linalg.norm(s))
    if not np.isfinite(norm) or norm <= ZERO_LABEL_NORM:
        return np.asarray(STRAIGHT_AHEAD, dtype=np.float64)
    return s / norm


def fit_constant(dataset: object) -> dict[str, object]:
    """The best constant direction over all windows of a training
    :class:`~causalnav.data.windows.WindowDataset` (every window, not only the batches an epoch
    limit lets training see).

    Returns a JSON-able dict: ``direction`` (3 floats, unit, heading frame), ``train_cosine`` (its
    mean cosine on those windows, ``|S|/n``), ``train_labels`` (n) and ``train_windows``.
    Computed per episode with prefix sums, so it costs no image reads.
    """
    window = int(dataset.window)  # type: ignore[attr-defined]
    total, count = np.zeros(3), 0
    starts_by_slot: dict[int, list[int]] = {}
    for index in range(len(dataset)):  # type: ignore[arg-type]
        slot, start = dataset.window_index(index)  # type: ignore[attr-defined]
        starts_by_slot.setdefault(slot, []).append(start)
    for slot, starts in starts_by_slot.items():
        labels = np.asarray(dataset.labels(slot), dtype=np.float64)  # type: ignore[attr-defined]
        norm = np.linalg.norm(labels, axis=1)
        valid = np.isfinite(norm) & (norm > ZERO_LABEL_NORM)
        unit = np.where(valid[:, None], labels / np.where(valid, norm, 1.0)[:, None], 0.0)
        prefix = np.concatenate([np.zeros((1, 3)), np.cumsum(unit, axis=0)])
        prefix_n = np.concatenate([[0], np.cumsum(valid)])
        s = np.asarray(starts)
        total += (prefix[s + window] - prefix[s]).sum(axis=0)
        count += int((prefix_n[s + window] - prefix_n[s]).sum())
    direction = best_constant(total)
    return {
        "direction": [float(x) for x in direction],
        "train_cosine": float(np.dot(direction, total) / count) if count else float("nan"),
        "train_labels": count,
        "train_windows": len(dataset),  # type: ignore[arg-type]
    }


def constant_directions(labels: torch.Tensor, direction: torch.Tensor) -> torch.Tensor:
    """``direction (3,)`` repeated to the shape of ``labels (B, T, 3)`` (a pilot that ignores its
    images), on the labels' device and dtype."""
    return direction.to(device=labels.device, dtype=labels.dtype).expand_as(labels)
