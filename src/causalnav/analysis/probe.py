"""Can the conv head read the target from the frames? A privileged probe of a dataset.

Counting the target's pixels (:mod:`causalnav.analysis.target_pixels`) says whether the cube is
drawn at all; this probe asks whether the paper's conv head (or the keypoint head,
``ProbeConfig.readout``), trained on the dataset's own frames, learns to *read* where it is, and
whether it can read the expert's wanted direction from the same frame. For each quantity a fresh
head (:func:`~causalnav.models.conv_head.make_conv_head`) with a small readout (linear 64, ReLU,
linear 1) is trained frame by frame (no memory) on the train split and scored on the validation
split, beside the best constant (the train split's median):

- ``target bearing``: the target's azimuth from the heading, degrees (from the recorded state);
- ``target elevation``: its angle above the horizontal, degrees;
- ``label lateral`` and ``label vertical``: the angles of the expert's label (dataset format 2)
  from the heading's forward axis, degrees;
- ``avoid lateral`` and ``avoid vertical``: the same angles of the avoid label
  (:mod:`causalnav.expert.avoid`), in datasets relabelled with ``causalnav data relabel DATA
  --label avoid``;
- ``avoid detour``: the avoid label's lateral angle minus the target's bearing, what the label
  adds to the target direction (0 where the corridor is free). The avoid label agrees with the
  target direction on most frames, so ``avoid lateral`` is read about as well as the bearing
  whether or not the detours are; this row asks about the detours alone.

Only frames with the target inside the camera's field of view count. A quantity the head fits
on the train split but not on the validation split is memorised from the few scenes, not read.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from causalnav.data.relabel import is_relabelled, read_relabelled
from causalnav.errors import ConfigError, DataError
from causalnav.geometry import quaternion_yaw, wrap_angle

if TYPE_CHECKING:
    import torch

    from causalnav.data.reader import Dataset

__all__ = ["AVOID_QUANTITIES", "ProbeConfig", "ProbeRow", "probe", "probe_quantities", "write_probe"]

#: the angles of the avoid label (rows only for a relabelled dataset)
AVOID_QUANTITIES = ("avoid lateral", "avoid vertical", "avoid detour")
QUANTITIES = ("target bearing", "target elevation", "label lateral", "label vertical", *AVOID_QUANTITIES)
#: the quantities whose sign a left-right mirror image flips
LATERAL = ("target bearing", "label lateral", "avoid lateral", "avoid detour")


@dataclass(frozen=True)
class ProbeConfig:
    """Settings of :func:`probe`: ``epochs`` over the train frames in batches of ``batch_size``
    (Adam, ``lr``), torch seeded with ``seed``; at most ``max_frames`` frames per split (evenly
    spaced; None: all); ``flip``: the train split doubled by its mirror images."""

    epochs: int = 15
    batch_size: int = 64
    lr: float = 1e-3
    seed: int = 0
    max_frames: int | None = None
    #: also train on every frame mirrored left-right, its lateral angles negated
    flip: bool = False
    #: the image encoder probed, one of :data:`causalnav.models.conv_head.READOUTS`
    readout: str = "flatten"
    #: the quantities probed, of :data:`QUANTITIES` (None: every one the dataset has)
    quantities: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.quantities is not None:
            unknown = [q for q in self.quantities if q not in QUANTITIES]
            if unknown or not self.quantities:
                raise ConfigError(f"probe quantities {list(self.quantities)}; choose one or more of "
                                  f"{', '.join(QUANTITIES)}")
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0:
            raise ConfigError(f"probe epochs={self.epochs}, batch_size={self.batch_size} must be >= 1 "
                              f"and lr={self.lr} > 0")
        from causalnav.models.conv_head import check_readout

        check_readout(self.readout)
        if self.max_frames is not None and self.max_frames < 2:
            raise ConfigError(f"max_frames={self.max_frames} must be >= 2 (or None: every frame)")


@dataclass(frozen=True)
class ProbeRow:
    """One quantity: the fit on the train split, the score on the validation split (R^2,
    correlation, median absolute error in degrees) and the constant's median error."""

    quantity: str
    train_frames: int
    val_frames: int
    train_r2: float
    val_r2: float
    val_corr: float
    val_median_error_deg: float
    constant_median_error_deg: float

    @property
    def reads_it(self) -> bool:
        """Whether the head reads it on held-out frames: it explains some of their variance
        (R^2 > 0) and its median error is below the constant's."""
        return self.val_r2 > 0 and self.val_median_error_deg < self.constant_median_error_deg


def probe_quantities(dataset: Dataset, slot: int) -> tuple[NDArray[np.bool_], dict[str, NDArray[np.float64]]]:
    """Per record of one episode: whether the target is in the camera's view, and each of
    :data:`QUANTITIES` in radians (NaN where undefined; the label angles only with expert labels,
    the avoid angles only where the episode is relabelled)."""
    position, target = dataset.read(slot, "position"), dataset.read(slot, "target")
    yaw = quaternion_yaw(dataset.read(slot, "quaternion"))
    d = target - position
    bearing = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw)
    elevation = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    half = math.radians(float(dataset.attrs(slot).get("camera", {}).get("fovy_deg", 90.0))) / 2
    with np.errstate(invalid="ignore"):
        in_view = np.isfinite(bearing) & (np.abs(bearing) < half) & (np.abs(elevation) < half)
    out = {"target bearing": bearing, "target elevation": elevation}
    if dataset.has_expert_labels(slot):
        label = dataset.read(slot, "label").astype(np.float64)
        out["label lateral"] = np.arctan2(label[:, 1], label[:, 0])
        out["label vertical"] = np.arcsin(np.clip(label[:, 2], -1.0, 1.0))
    if is_relabelled(dataset, slot, "avoid"):
        avoid = read_relabelled(dataset, slot, "avoid")[0].astype(np.float64)
        out["avoid lateral"] = np.arctan2(avoid[:, 1], avoid[:, 0])
        out["avoid vertical"] = np.arcsin(np.clip(avoid[:, 2], -1.0, 1.0))
        out["avoid detour"] = wrap_angle(out["avoid lateral"] - bearing)
    return in_view, out


def _split(dataset: Dataset, name: str, max_frames: int | None) -> tuple[NDArray[np.uint8], dict[str, NDArray[np.float64]]]:
    frames, values = [], {}
    for entry in dataset.split(name):
        in_view, quantities = probe_quantities(dataset, entry.slot)
        if not in_view.any():
            continue
        frames.append(dataset.read(entry.slot, "image")[in_view])
        for key, v in quantities.items():
            values.setdefault(key, []).append(v[in_view])
    if not frames:
        raise DataError(f"the {name} split of {dataset.root} has no frame with the target in view; "
                        "probe a dataset of a task with a target (static, chase, ...)")
    images = np.concatenate(frames)
    columns = {k: np.concatenate(v) for k, v in values.items() if len(v) == len(frames)}
    if max_frames is not None and len(images) > max_frames:
        keep = np.linspace(0, len(images) - 1, max_frames).round().astype(int)
        images, columns = images[keep], {k: v[keep] for k, v in columns.items()}
    return images, columns


def probe(dataset: Dataset, config: ProbeConfig | None = None) -> list[ProbeRow]:
    """Train and score one head per quantity on ``dataset`` (see the module's docstring)."""
    import torch

    from causalnav.models.conv_head import make_conv_head
    from causalnav.models.inputs import frames_to_input

    config = config or ProbeConfig()
    train_images, train_values = _split(dataset, "train", config.max_frames)
    val_images, val_values = _split(dataset, "val", config.max_frames)
    x_train, x_val = frames_to_input(train_images), frames_to_input(val_images)
    rows = []
    for quantity in config.quantities or QUANTITIES:
        if quantity not in train_values or quantity not in val_values:
            continue
        ok_train, ok_val = np.isfinite(train_values[quantity]), np.isfinite(val_values[quantity])
        y_train = torch.from_numpy(train_values[quantity][ok_train].astype(np.float32))[:, None]
        y_val = val_values[quantity][ok_val]
        xt, xv = x_train[torch.from_numpy(ok_train)], x_val[torch.from_numpy(ok_val)]
        if config.flip:  # (N, 3, H, W): mirror the width
            xt = torch.cat([xt, xt.flip(-1)])
            y_train = torch.cat([y_train, -y_train if quantity in LATERAL else y_train])
        if len(y_train) < 2 or len(y_val) < 2:
            continue
        torch.manual_seed(config.seed)
        head = make_conv_head(dataset.image_size[0], config.readout)
        net = torch.nn.Sequential(head, torch.nn.Flatten(), torch.nn.Linear(head.num_features, 64),
                                  torch.nn.ReLU(), torch.nn.Linear(64, 1))
        optimiser = torch.optim.Adam(net.parameters(), lr=config.lr)
        generator = torch.Generator().manual_seed(config.seed)
        for _ in range(config.epochs):
            order = torch.randperm(len(xt), generator=generator)
            for i in range(0, len(xt), config.batch_size):
                batch = order[i:i + config.batch_size]
                optimiser.zero_grad()
                loss = ((net(xt[batch]) - y_train[batch]) ** 2).mean()
                loss.backward()
                optimiser.step()
        fit, predicted = _predict(net, xt), _predict(net, xv)
        y_fit = y_train[:, 0].numpy().astype(np.float64)
        constant = float(np.median(y_fit))
        corr = float(np.corrcoef(predicted, y_val)[0, 1]) if predicted.std() > 0 and y_val.std() > 0 else 0.0
        rows.append(ProbeRow(
            quantity, len(y_fit), len(y_val), _r2(fit, y_fit), _r2(predicted, y_val), corr,
            math.degrees(float(np.median(np.abs(predicted - y_val)))),
            math.degrees(float(np.median(np.abs(constant - y_val))))))
    return rows


def _predict(net: torch.nn.Module, images: torch.Tensor, batch: int = 512) -> NDArray[np.float64]:
    """The net's output on every frame, in batches (a full-resolution head on thousands of
    frames at once would hold gigabytes of activations)."""
    import torch

    with torch.no_grad():
        out = [net(images[i:i + batch])[:, 0] for i in range(0, len(images), batch)]
    return torch.cat(out).numpy().astype(np.float64)


def _r2(predicted: NDArray[np.float64], actual: NDArray[np.float64]) -> float:
    variance = float(actual.var())
    return 1.0 - float(((predicted - actual) ** 2).mean()) / variance if variance > 0 else 0.0


def markdown(rows: list[ProbeRow], source: str, config: ProbeConfig) -> str:
    """The probe's table with its legend."""
    lines = ["# Can the conv head read the target? (privileged probe)", "",
             f"Dataset `{source}`; a fresh `{config.readout}` head + readout per quantity, {config.epochs} epochs "
             f"on the train split's frames with the target in view{' and their mirror images' if config.flip else ''}, "
             "scored on the validation "
             f"split (seed {config.seed}). Median |error| in degrees beside the constant's (the train "
             "median); R^2 on train against validation tells reading from memorising.", "",
             "| quantity | train frames | val frames | R^2 train | R^2 val | corr val | median error val | constant | reads it? |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r.quantity} | {r.train_frames} | {r.val_frames} | {r.train_r2:.2f} | {r.val_r2:.2f} | "
                     f"{r.val_corr:.2f} | {r.val_median_error_deg:.1f} | {r.constant_median_error_deg:.1f} | "
                     f"{'yes' if r.reads_it else 'no'} |")
    return "\n".join(lines) + "\n"


def write_probe(rows: list[ProbeRow], out: Path, source: str, config: ProbeConfig) -> tuple[Path, Path]:
    """``probe.md`` and ``probe.json`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    md, js = out / "probe.md", out / "probe.json"
    md.write_text(markdown(rows, source, config))
    js.write_text(json.dumps({"dataset": source, "config": asdict(config),
                              "rows": [asdict(r) | {"reads_it": r.reads_it} for r in rows]}, indent=1))
    return md, js
