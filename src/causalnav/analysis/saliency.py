"""Where a policy looks: VisualBackProp and integrated gradients over the shared conv head.

Both methods take a :class:`~causalnav.models.Policy` and a batch of frames and return one
saliency map per frame, ``float32`` numpy ``(N, H, W)`` in ``[0, 1]`` at input resolution
(pixels of the camera image, row 0 at the top). Accepted frames (see :func:`as_image_batch`):

- a torch tensor ``float (N, 3, H, W)`` in ``[0, 1]`` (what :meth:`Policy.step` takes);
- a numpy array ``uint8 (N, H, W, 3)`` (what datasets store), scaled by 1/255;
- a numpy array ``float (N, 3, H, W)`` in ``[0, 1]``.

``H = W = policy.config.image_size``; another size raises :class:`ConfigError` naming both.

Methods (by name in :data:`SALIENCY_METHODS`, for :func:`saliency`):

- ``visual-backprop`` (Bojarski et al. 2016): from the activations alone, no gradients. Fast
  (the benchmark ``benchmarks/saliency.py`` measures it against a forward pass).
- ``integrated-gradients`` (Sundararajan et al. 2017, via Captum): attributes the *cosine of
  the policy's output direction to its un-perturbed direction*, for one step from the zero
  state, to the pixels, along the straight path from a black image. An independent check on
  VisualBackProp: :func:`saliency_agreement` gives their per-frame correlations.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from causalnav.errors import ConfigError, unknown_name
from causalnav.models import Policy

__all__ = [
    "SALIENCY_METHODS",
    "SaliencyAgreement",
    "as_image_batch",
    "integrated_gradients",
    "normalize_maps",
    "overlay_saliency",
    "saliency",
    "saliency_agreement",
    "visual_backprop",
]

ImageBatch = torch.Tensor | NDArray[Any]


# -- inputs ---------------------------------------------------------------------------------------
def as_image_batch(policy: Policy, images: ImageBatch) -> torch.Tensor:
    """Frames as the policy takes them: ``float (N, 3, H, W)`` in [0, 1] on its device/dtype.

    ``images``: torch ``float (N, 3, H, W)``, numpy ``uint8 (N, H, W, 3)`` or numpy
    ``float (N, 3, H, W)``. Raises ConfigError on another rank, layout, dtype or size, or on
    float values outside [0, 1].
    """
    if isinstance(images, np.ndarray):
        if images.dtype == np.uint8:
            if images.ndim != 4 or images.shape[-1] != 3:
                raise ConfigError(
                    f"uint8 frames must be (N, H, W, 3) RGB, got shape {images.shape}"
                    + ("; add a batch axis with images[None]" if images.ndim == 3 else "")
                )
            _check_size(policy, images.shape[1], images.shape[2])
            from causalnav.models.inputs import frames_to_input

            tensor = frames_to_input(images)  # the policy's own recipe (training, the pilot)
        elif np.issubdtype(images.dtype, np.floating):
            tensor = torch.from_numpy(np.ascontiguousarray(images))
        else:
            raise ConfigError(
                f"frames must be uint8 (N, H, W, 3) or float (N, 3, H, W), got dtype {images.dtype}"
            )
    elif isinstance(images, torch.Tensor):
        tensor = images
    else:
        raise ConfigError(
            f"frames must be a torch tensor or a numpy array, got {type(images).__name__}"
        )
    if tensor.dim() != 4 or tensor.shape[1] != 3:
        hint = "; add a batch axis with images[None]" if tensor.dim() == 3 else ""
        if tensor.dim() == 4 and tensor.shape[-1] == 3:
            hint = "; float frames are channels first, transpose (N, H, W, 3) to (N, 3, H, W)"
        raise ConfigError(f"float frames must be (N, 3, H, W), got shape {tuple(tensor.shape)}{hint}")
    if not tensor.is_floating_point():
        raise ConfigError(
            f"tensor frames must be float (N, 3, H, W) in [0, 1], got dtype {tensor.dtype}; "
            "scale uint8 frames with images.float() / 255"
        )
    _check_size(policy, tensor.shape[2], tensor.shape[3])
    if tensor.numel() and (tensor.min() < 0.0 or tensor.max() > 1.0):
        raise ConfigError(
            f"float frames must be in [0, 1], got values in [{float(tensor.min()):.3g}, "
            f"{float(tensor.max()):.3g}]; divide 0..255 frames by 255"
        )
    p = next(policy.parameters())
    return tensor.to(device=p.device, dtype=p.dtype)


def _check_size(policy: Policy, height: int, width: int) -> None:
    size = policy.config.image_size
    if (height, width) != (size, size):
        raise ConfigError(
            f"this {policy.config.name!r} policy takes {size}x{size} frames, got "
            f"{height}x{width}; resize the frames to {size}x{size} or use a policy built with "
            f"image_size={height}"
        )


@contextlib.contextmanager
def _eval_mode(module: nn.Module) -> Iterator[None]:
    # Dropout off while explaining; the caller's train/eval mode comes back afterwards.
    was_training = module.training
    module.eval()
    try:
        yield
    finally:
        module.train(was_training)


def normalize_maps(maps: torch.Tensor) -> torch.Tensor:
    """Min-max normalise each map of ``(N, h, w)`` to [0, 1] (per image).

    A constant map has no range: it becomes all ones if its value is positive (uniformly
    active), all zeros if it is zero.
    """
    flat = maps.reshape(maps.shape[0], -1)
    lo = flat.amin(dim=1, keepdim=True)
    span = flat.amax(dim=1, keepdim=True) - lo
    flat_out = torch.where(span > 0, (flat - lo) / span.clamp_min(1e-30), (flat > 0).to(flat.dtype))
    return flat_out.reshape(maps.shape)


# -- VisualBackProp -------------------------------------------------------------------------------
def visual_backprop(policy: Policy, images: ImageBatch) -> NDArray[np.float32]:
    """VisualBackProp maps ``float32 (N, H, W)`` in [0, 1] of ``policy``'s conv head.

    Each conv layer's ReLU output is averaged over its channels and min-max normalised per image
    (:func:`normalize_maps`). From the deepest layer up, the running map is scaled up by a
    transposed convolution of ones with that layer's kernel and stride (sized exactly to the
    shallower layer's map, finally to the input), multiplied point-wise into the shallower
    averaged map, and so on down to input resolution; the result is normalised per image. A
    frame on which the head is silent everywhere gets an all-zero map. No gradients.
    """
    x = as_image_batch(policy, images)
    head = policy.conv
    with torch.no_grad():
        maps = [normalize_maps(m.mean(dim=1)) for m in head.feature_maps(x)]
        sizes = [tuple(x.shape[-2:])] + [tuple(m.shape[-2:]) for m in maps[:-1]]
        current = maps[-1].unsqueeze(1)
        for layer in range(len(maps) - 1, -1, -1):
            current = _scale_up(current, head.convs[layer], sizes[layer])
            if layer > 0:
                current = current * maps[layer - 1].unsqueeze(1)
        out = normalize_maps(current[:, 0])
    return out.to(torch.float32).cpu().numpy()


def _scale_up(m: torch.Tensor, conv: nn.Conv2d, size: tuple[int, ...]) -> torch.Tensor:
    """``(N, 1, h, w)`` -> ``(N, 1, *size)``: transposed conv of ones with ``conv``'s geometry.

    Equivalent to ``nn.ConvTranspose2d(...)(m, output_size=size)``: the output padding that makes
    the shape exactly ``size`` (the input of the valid conv) is computed here.
    """
    kernel, stride = conv.kernel_size, conv.stride
    padding, dilation = conv.padding, conv.dilation
    if isinstance(padding, str):
        raise ConfigError(f"VisualBackProp needs numeric conv padding, got {padding!r}")
    extra = []
    for axis in range(2):
        base = (m.shape[2 + axis] - 1) * stride[axis] - 2 * padding[axis]
        base += dilation[axis] * (kernel[axis] - 1) + 1
        pad = size[axis] - base
        if not 0 <= pad < max(stride[axis], dilation[axis]):
            raise ConfigError(f"cannot scale a map of {tuple(m.shape[2:])} up to {size} by {conv}")
        extra.append(pad)
    ones = m.new_ones(1, 1, *kernel)
    return nn.functional.conv_transpose2d(
        m, ones, stride=stride, padding=padding, output_padding=tuple(extra), dilation=dilation
    )


# -- integrated gradients -------------------------------------------------------------------------
def integrated_gradients(
    policy: Policy, images: ImageBatch, steps: int = 32, batch_size: int = 256
) -> NDArray[np.float32]:
    """Integrated-gradients maps ``float32 (N, H, W)`` in [0, 1] (Captum ``IntegratedGradients``).

    Target: for each frame alone (one :meth:`Policy.step` from the zero state, so the conv head,
    the feature projection and one cell step), the cosine between the direction the policy
    outputs and the direction ``d0`` it outputs on the un-perturbed frame. The cosine is what
    the training loss scores and what the flight loop uses (directions are normalised), so the
    magnitude of the raw 3-vector does not count. Baseline: a black frame (all zeros).
    ``steps`` Gauss-Legendre points along the path; ``batch_size`` path points per forward pass.
    The attribution is taken in absolute value, summed over the 3 channels and min-max
    normalised per frame. The sum of one frame's attributions (before abs) is
    ``1 - cos(d(black), d0)``, so a frame whose direction does not change from black has
    little to attribute and a noisy map. Dropout is off while attributing.
    """
    from captum.attr import IntegratedGradients

    if steps < 2:
        raise ConfigError(f"integrated gradients needs steps >= 2, got {steps}")
    if batch_size < 1:
        raise ConfigError(f"batch_size must be >= 1, got {batch_size}")
    x = as_image_batch(policy, images)

    def cosine_to_reference(frames: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
        direction, _ = policy.step(frames)
        return nn.functional.cosine_similarity(direction, reference, dim=-1)

    with _eval_mode(policy):
        with torch.no_grad():
            reference, _ = policy.step(x)
        with torch.enable_grad():
            attributions = IntegratedGradients(cosine_to_reference).attribute(
                x,
                baselines=torch.zeros_like(x),
                additional_forward_args=(reference,),
                n_steps=steps,
                internal_batch_size=max(batch_size, 1),
            )
    maps = normalize_maps(attributions.detach().abs().sum(dim=1))
    return maps.to(torch.float32).cpu().numpy()


#: Saliency methods by name: ``fn(policy, images) -> float32 (N, H, W) in [0, 1]``.
SALIENCY_METHODS: dict[str, Callable[..., NDArray[np.float32]]] = {
    "visual-backprop": visual_backprop,
    "integrated-gradients": integrated_gradients,
}


def saliency(
    policy: Policy, images: ImageBatch, method: str = "visual-backprop", **options: Any
) -> NDArray[np.float32]:
    """Maps ``float32 (N, H, W)`` in [0, 1] by the method named in :data:`SALIENCY_METHODS`.

    ``options`` go to the method (``steps=``, ``batch_size=`` for integrated gradients).
    """
    if method not in SALIENCY_METHODS:
        raise unknown_name("saliency method", method, SALIENCY_METHODS)
    return SALIENCY_METHODS[method](policy, images, **options)


# -- comparing methods ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SaliencyAgreement:
    """Per-frame agreement of two sets of maps; ``nan`` where a frame's map is constant.

    Attributes:
        pearson: ``(N,)`` Pearson correlation of the two maps' pixels.
        spearman: ``(N,)`` Spearman rank correlation of the pixels (ties get average ranks).
    """

    pearson: NDArray[np.float64]
    spearman: NDArray[np.float64]

    def summary(self) -> dict[str, float]:
        """Means over the frames that have a value, and how many frames those are."""
        ok = np.isfinite(self.pearson) & np.isfinite(self.spearman)
        n = int(ok.sum())
        return {
            "frames": n,
            "pearson_mean": float(self.pearson[ok].mean()) if n else float("nan"),
            "spearman_mean": float(self.spearman[ok].mean()) if n else float("nan"),
        }


def saliency_agreement(maps_a: NDArray[Any], maps_b: NDArray[Any]) -> SaliencyAgreement:
    """Pearson and Spearman correlations, frame by frame, of two ``(N, H, W)`` map stacks."""
    from scipy.stats import rankdata

    a = np.asarray(maps_a, dtype=np.float64)
    b = np.asarray(maps_b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 3:
        raise ConfigError(f"map stacks must both be (N, H, W), got {a.shape} and {b.shape}")
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    return SaliencyAgreement(
        pearson=_row_correlation(a, b),
        spearman=_row_correlation(rankdata(a, axis=1), rankdata(b, axis=1)),
    )


def _row_correlation(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    den = np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = (a * b).sum(axis=1) / den
    return np.where(den > 0, r, np.nan)


# -- pictures -------------------------------------------------------------------------------------
def overlay_saliency(
    images: NDArray[np.uint8], maps: NDArray[Any], alpha: float = 0.5, cmap: str = "inferno"
) -> NDArray[np.uint8]:
    """Frames ``uint8 (N, H, W, 3)`` blended with their maps ``(N, H, W)`` in [0, 1] coloured by
    ``cmap``: ``(1 - alpha * m) * image + alpha * m * colour(m)``, so unseen pixels stay as
    they were."""
    import matplotlib

    images = np.asarray(images)
    maps = np.clip(np.asarray(maps, dtype=np.float32), 0.0, 1.0)
    if images.dtype != np.uint8 or images.ndim != 4 or images.shape[:3] != maps.shape:
        raise ConfigError(
            f"overlay needs uint8 frames (N, H, W, 3) and maps (N, H, W) of the same N, H, W, "
            f"got {images.dtype} {images.shape} and {maps.shape}"
        )
    colour = matplotlib.colormaps[cmap](maps)[..., :3].astype(np.float32)
    weight = alpha * maps[..., None]
    out = (1.0 - weight) * (images.astype(np.float32) / 255.0) + weight * colour
    return np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)
