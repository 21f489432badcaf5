"""One input recipe: a recorded frame becomes the same model input on every path.

The training windows (through the training data module), the network pilot in flight and
saliency all turn a uint8 frame ``(H, W, 3)`` into the policy's input with
:func:`causalnav.models.inputs.frames_to_input`; here a frame read back from a dataset folder
gives the same float tensor on all three, equal to ``pixel / 255`` computed independently.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from causalnav.analysis.saliency import as_image_batch
from causalnav.data.reader import open_dataset
from causalnav.data.synthetic import write_synthetic_dataset
from causalnav.errors import ConfigError
from causalnav.models import build_model
from causalnav.models.inputs import frames_to_input
from causalnav.models.run import FlightSpec
from causalnav.pilots import PolicyPilot
from causalnav.training import TrainConfig
from causalnav.training.datamodule import WindowDataModule, read_dataset_info

SIZE = 32
WINDOW = 8


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("inputs") / "ds", episodes=3, length=40,
                                   image_size=SIZE, val_fraction=0.0)


def _pilot_input(policy: Any, frame: np.ndarray) -> torch.Tensor:
    """What :class:`PolicyPilot` hands ``policy.step`` for ``frame`` in flight."""
    seen: list[torch.Tensor] = []
    step = policy.step

    def spy(image: torch.Tensor, state: Any = None, dt: Any = None) -> Any:
        seen.append(image.clone(memory_format=torch.preserve_format))
        return step(image, state, dt)

    flight = FlightSpec(speed=2.0, yaw="target", yaw_rate=1.0, control_rate_hz=20.0, task="static",
                        world="forest", image_size=SIZE)
    pilot = PolicyPilot(policy, flight, "paper")
    policy.step = spy
    try:
        pilot.act({"image": frame}, {"yaw": 0.0, "position": np.zeros(3), "marker": np.array([5.0, 0.0, 1.0])})
    finally:
        del policy.step
    (image,) = seen
    return image


def test_a_recorded_frame_gives_the_same_input_in_training_in_flight_and_in_saliency(
        dataset: Path, tmp_path: Path) -> None:
    config = TrainConfig(model="cnn", data=str(dataset), window=WINDOW, stride=4, out=str(tmp_path))
    module = WindowDataModule(config, read_dataset_info(dataset))
    windows = module._windows("train")
    slot, start = windows.window_index(1)
    images, _ = windows[1]  # training: (WINDOW, 3, H, W)
    frames = open_dataset(dataset).read(slot, "image", start, start + WINDOW)  # uint8 (T, H, W, 3)
    expected = torch.from_numpy(frames.astype(np.float32) / np.float32(255.0)).permute(0, 3, 1, 2)

    policy = build_model("cnn", image_size=SIZE).eval()
    for j in (0, WINDOW - 1):
        flight = _pilot_input(policy, frames[j])[0]  # in flight: (1, 3, H, W)
        explained = as_image_batch(policy, frames[j : j + 1])[0]  # saliency
        assert images.dtype == flight.dtype == explained.dtype == torch.float32
        assert torch.equal(images[j], expected[j])
        assert torch.equal(flight, expected[j]) and torch.equal(explained, expected[j])
        assert flight.stride() == explained.stride()  # the same layout in flight and in saliency
        with torch.no_grad():  # and the network reads them alike (float32 rounding of the layouts)
            torch.testing.assert_close(policy.encode(images[j : j + 1]), policy.encode(flight[None]),
                                       rtol=1e-5, atol=1e-6)


def test_frames_to_input_shapes_and_errors() -> None:
    frames = np.random.default_rng(0).integers(0, 256, (2, 5, 6, 8, 3), dtype=np.uint8)
    out = frames_to_input(frames)
    assert out.shape == (2, 5, 3, 6, 8) and float(out.max()) <= 1.0
    assert frames_to_input(frames[0, 0]).shape == (3, 6, 8)
    assert frames_to_input(frames, memory_format=torch.contiguous_format).is_contiguous()
    torch.testing.assert_close(frames_to_input(torch.from_numpy(frames)), out, rtol=0, atol=0)
    with pytest.raises(ConfigError, match="uint8"):
        frames_to_input(frames.astype(np.float32))
    with pytest.raises(ConfigError, match="uint8"):
        frames_to_input(frames[..., :2])
