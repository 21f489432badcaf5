"""Photometric augmentation: clear-weather training windows made to look like worse weather.

Training stays on clear-weather data, as in the paper; ``TrainConfig(augment=("photometric",))``
is an ablation that asks whether sight trained on clear frames gets more robust when those
frames are hazed, re-exposed, blurred and made noisy. Each training window draws one set of
parameters (every frame of the window alike, so a recurrent net sees one consistent camera),
from the run's augmentation generator (seeded from ``(seed, epoch)``). In the order a camera
meets them:

1. haze, with probability :data:`HAZE_P`: ``x <- (1 - h) x + h a`` toward a grey airlight
   ``a`` in :data:`AIRLIGHT`, ``h`` in :data:`HAZE` (``Fog-v0`` at 60 m blends a forest frame
   about 45 % toward its airlight of 0.75; the rains 15-25 % toward 0.67; without depth the
   blend is the same at every distance);
2. exposure: contrast ``c`` in :data:`CONTRAST` about the frame's mean luma, then gain ``g`` in
   :data:`GAIN` (``Dusk-v0`` halves a frame's brightness, heavy rain darkens it by 15 %);
3. blur, with probability :data:`BLUR_P`: a separable Gaussian of standard deviation in
   :data:`BLUR_SIGMA` times the image width (up to 1 px at 64 px; ``MotionBlur-v0``'s shake
   smear of up to 6 px at 256 px is 1.5 px long at 64 px, a standard deviation of 0.4 px);
4. sensor noise, with probability :data:`NOISE_P`: additive Gaussian, standard deviation
   ``k * sqrt(READ_NOISE**2 + SHOT_NOISE * m)`` with ``k`` in :data:`NOISE_LEVEL` and ``m`` the
   frame's mean luma (``SensorNoise-v0``'s read and shot noise at intensity ``k``, the shot
   noise taken at the mean level, not per pixel: one pass fewer); drawn independently per
   pixel and frame, as a sensor's;

then clamped to [0, 1]. Only torch tensor operations on the whole batch: no loop over windows
or frames. The weathers themselves (:mod:`causalnav.weather`) stay a simulation stage; these
are small tensor re-implementations of the effects they have on a frame.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

#: Probability that a window is hazed.
HAZE_P = 0.5
#: Range of the haze blend factor ``h`` (0: clear, 1: all airlight).
HAZE = (0.1, 0.5)
#: Range of the grey level (0-1, all channels alike) the haze blends toward.
AIRLIGHT = (0.55, 0.85)
#: Range of the contrast factor about the frame's mean luma (1: unchanged).
CONTRAST = (0.8, 1.25)
#: Range of the brightness gain (1: unchanged).
GAIN = (0.6, 1.3)
#: Probability that a window is blurred.
BLUR_P = 0.5
#: Range of the blur's standard deviation as a fraction of the image width.
BLUR_SIGMA = (0.25 / 64, 1.0 / 64)
#: Probability that a window gets sensor noise.
NOISE_P = 0.5
#: Range of the noise level ``k`` (``SensorNoise-v0``'s intensity).
NOISE_LEVEL = (0.3, 1.5)
#: Read noise standard deviation in 0-1 units (``SensorNoise-v0``: 6 of 255).
READ_NOISE = 6.0 / 255.0
#: Shot noise variance per unit of signal in 0-1 units (``SensorNoise-v0``: 1.2 per 8-bit unit).
SHOT_NOISE = 1.2 / 255.0
#: Luma weights (ITU-R BT.601), RGB.
LUMA = (0.299, 0.587, 0.114)


def _uniform(n: int, low_high: tuple[float, float], generator: torch.Generator) -> torch.Tensor:
    low, high = low_high
    return low + (high - low) * torch.rand(n, generator=generator)


def _chance(n: int, p: float, generator: torch.Generator) -> torch.Tensor:
    return (torch.rand(n, generator=generator) < p).float()


def draw_photometric(windows: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """The per-window parameters of :func:`photometric`: float32 CPU tensors ``(windows,)``.

    ``haze`` (blend factor, 0 for an unhazed window), ``airlight``, ``contrast``, ``gain``,
    ``blur`` (standard deviation as a fraction of the image width, 0: no blur), ``noise``
    (noise level ``k``, 0: none), and ``noise_seed``, int64 ``(1,)``: the seed of the noise's
    own generator on the images' device (so the pixel noise is drawn where the images are).
    Always draws the same amount from ``generator``, whatever it draws.
    """
    b = windows
    return {
        "haze": _chance(b, HAZE_P, generator) * _uniform(b, HAZE, generator),
        "airlight": _uniform(b, AIRLIGHT, generator),
        "contrast": _uniform(b, CONTRAST, generator),
        "gain": _uniform(b, GAIN, generator),
        "blur": _chance(b, BLUR_P, generator) * _uniform(b, BLUR_SIGMA, generator),
        "noise": _chance(b, NOISE_P, generator) * _uniform(b, NOISE_LEVEL, generator),
        "noise_seed": torch.randint(0, 2**62, (1,), generator=generator),
    }


def gaussian_blur(images: torch.Tensor, sigma_px: torch.Tensor, radius: int) -> torch.Tensor:
    """Blur each window of ``images (N, T, C, H, W)`` with its own separable Gaussian.

    ``sigma_px (N,)``: standard deviation in pixels (0 leaves the window exactly as it is);
    ``radius``: half width of the kernel in pixels (at least ``3 * sigma_px.max()`` for an
    untruncated kernel). Borders repeat the edge pixels. One depthwise convolution per axis.
    """
    n, t, c, h, w = images.shape
    offsets = torch.arange(-radius, radius + 1, dtype=images.dtype, device=images.device)
    sigma = sigma_px.to(images.device, images.dtype).clamp_min(1e-3)[:, None]
    kernel = torch.exp(-0.5 * (offsets[None, :] / sigma) ** 2)  # (N, K); sigma 0: a delta
    kernel = (kernel / kernel.sum(dim=1, keepdim=True)).repeat_interleave(t * c, dim=0)
    x = images.reshape(1, n * t * c, h, w)
    x = F.conv2d(F.pad(x, (radius, radius, 0, 0), mode="replicate"), kernel[:, None, None, :], groups=n * t * c)
    x = F.conv2d(F.pad(x, (0, 0, radius, radius), mode="replicate"), kernel[:, None, :, None], groups=n * t * c)
    return x.reshape(n, t, c, h, w)


def apply_photometric(images: torch.Tensor, params: dict[str, torch.Tensor]) -> torch.Tensor:
    """``images (B, T, 3, H, W)`` in [0, 1] under the window parameters of :func:`draw_photometric`
    -> a new tensor of the same shape, dtype and device, in [0, 1]."""
    b, _, _, _, w = images.shape
    dev, src = images.device, images.float()

    def per_window(name: str) -> torch.Tensor:
        return params[name].to(dev, torch.float32).reshape(b, 1, 1, 1, 1)

    # haze, contrast and gain fused into one affine map per frame, x <- scale * x + shift: the
    # hazed frame (1 - h) x + h a has mean luma (1 - h) m + h a (the luma weights sum to 1)
    haze, airlight = per_window("haze"), per_window("airlight")
    contrast, gain = per_window("contrast"), per_window("gain")
    luma = torch.tensor(LUMA, device=dev).reshape(1, 1, 3, 1, 1)
    mean = (src.mean(dim=(3, 4), keepdim=True) * luma).sum(dim=2, keepdim=True)  # (B, T, 1, 1, 1)
    hazed_mean = (1.0 - haze) * mean + haze * airlight
    scale = gain * contrast * (1.0 - haze)
    shift = gain * ((1.0 - contrast) * hazed_mean + contrast * haze * airlight)
    x = torch.addcmul(shift, src, scale)  # a new float32 tensor (B, T, 3, H, W)
    blurred = torch.nonzero(params["blur"] > 0).flatten().to(dev)
    if blurred.numel():
        radius = max(1, math.ceil(3.0 * BLUR_SIGMA[1] * w))
        x[blurred] = gaussian_blur(x[blurred], params["blur"].to(dev)[blurred] * w, radius)
    noisy = torch.nonzero(params["noise"] > 0).flatten().to(dev)
    if noisy.numel():
        noise_gen = torch.Generator(device=dev).manual_seed(int(params["noise_seed"][0]))
        # the shot noise at the frame's mean luma (gain * hazed_mean: contrast keeps the mean)
        level = (READ_NOISE**2 + SHOT_NOISE * (gain * hazed_mean).clamp(0.0, 1.0)).sqrt_()
        level = level[noisy] * params["noise"].to(dev, torch.float32)[noisy].reshape(-1, 1, 1, 1, 1)
        sub = x[noisy]
        x[noisy] = sub.addcmul_(torch.randn(sub.shape, generator=noise_gen, device=dev), level)
    return x.clamp_(0.0, 1.0).to(images.dtype)


def photometric(images: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Haze, exposure, blur and sensor noise of ``images (B, T, 3, H, W)`` in [0, 1], drawn per
    window from ``generator`` (a CPU ``torch.Generator``; the same state gives the same output)
    -> a new tensor of the same shape, dtype and device, in [0, 1]. See the module docstring."""
    return apply_photometric(images, draw_photometric(images.shape[0], generator))
