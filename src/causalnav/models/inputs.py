"""The policy's input: how a recorded or rendered camera frame becomes what the network reads.

:func:`frames_to_input` is the one recipe, used by the training windows (through the training
side, see :class:`causalnav.training.datamodule`), the network pilot
(:class:`causalnav.pilots.PolicyPilot`) and saliency (:func:`causalnav.analysis.as_image_batch`):
a train/serve skew cannot come from three copies drifting apart.
"""

from __future__ import annotations

import numpy as np
import torch

from causalnav.errors import ConfigError

__all__ = ["frames_to_input"]


def frames_to_input(frames: np.ndarray | torch.Tensor, *, device: torch.device | str | None = None,
                    dtype: torch.dtype = torch.float32,
                    memory_format: torch.memory_format = torch.preserve_format) -> torch.Tensor:
    """uint8 RGB frames ``(..., H, W, 3)`` (numpy or torch) -> the model input
    ``(..., 3, H, W)`` in [0, 1] (``pixel / 255``) of ``dtype`` on ``device``.

    One frame ``(H, W, 3)`` gives ``(3, H, W)``; a window ``(T, H, W, 3)`` gives
    ``(T, 3, H, W)``. ``ConfigError`` for another dtype or a last axis other than 3.

    Layout: by default the result keeps the frames' pixel-interleaved (channels-last) strides,
    as the pilot and saliency have always fed the network; training asks for
    ``memory_format=torch.contiguous_format``, as its windows have always been. The values are
    the same either way; the conv's float32 rounding can differ by ~1e-7 between the two layouts.
    """
    tensor = torch.from_numpy(np.ascontiguousarray(frames)) if isinstance(frames, np.ndarray) else frames
    if tensor.dtype != torch.uint8 or tensor.dim() < 3 or tensor.shape[-1] != 3:
        raise ConfigError(f"frames must be uint8 (..., H, W, 3) RGB, got {tensor.dtype} {tuple(tensor.shape)}")
    if device is not None:
        tensor = tensor.to(device)
    # uint8 -> float is exact, then an in-place scale
    return tensor.movedim(-1, -3).to(dtype, memory_format=memory_format).div_(255.0)
