"""The paper's loss: negative cosine similarity between predicted and expert directions."""

from __future__ import annotations

import torch
from torch.nn import functional as F

#: Labels with a norm below this are "no motion" and are left out of the loss.
ZERO_LABEL_NORM = 1e-6


def valid_label_mask(labels: torch.Tensor) -> torch.Tensor:
    """``(B, T)`` bool: the labels ``(B, T, 3)`` that carry a direction (finite, non-zero)."""
    norm = labels.norm(dim=-1)
    return torch.isfinite(norm) & (norm > ZERO_LABEL_NORM)


def cosine_terms(
    directions: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sum of ``-cos(directions, labels)`` over the valid steps, and the number of valid steps.

    Summing these over batches and dividing gives the exact mean over a whole data set. Shapes
    and the meaning of ``mask`` as in :func:`cosine_loss`. Returns two scalar tensors.
    """
    if directions.shape != labels.shape or directions.shape[-1] != 3:
        raise ValueError(
            f"directions {tuple(directions.shape)} and labels {tuple(labels.shape)} must both be "
            "(B, T, 3)"
        )
    valid = valid_label_mask(labels)
    if mask is not None:
        valid = valid & mask.to(torch.bool)
    safe_labels = torch.where(valid.unsqueeze(-1), labels, torch.ones_like(labels))
    cos = F.cosine_similarity(directions, safe_labels, dim=-1, eps=1e-8)
    weights = valid.to(cos.dtype)
    return -(cos * weights).sum(), weights.sum()


def cosine_loss(
    directions: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Mean of ``-cos(directions, labels)`` over the valid steps: -1 is perfect, 1 is opposite.

    Args:
        directions: ``(B, T, 3)`` network outputs (any scale).
        labels: ``(B, T, 3)`` expert directions, unit vectors in the heading frame; all-zero
            labels (the data marks steps without motion this way) are left out.
        mask: optional ``(B, T)`` bool of the steps to count, combined with the label mask.

    Returns:
        Scalar tensor; 0 when no step is valid (so it adds no gradient).
    """
    total, count = cosine_terms(directions, labels, mask)
    return total / count.clamp_min(1.0)
