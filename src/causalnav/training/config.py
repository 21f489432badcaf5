"""`TrainConfig`: every setting of one training run, frozen and validated at construction.

Defaults follow the paper's protocol (DESIGN.md section 4): Adam with lr 5e-4 and betas
(0.9, 0.999), batches of 8 windows of 64 steps, at most 30 epochs, the best epoch chosen on the
validation set.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from causalnav.errors import ConfigError, check_fields

#: The paper trains at most this many epochs.
MAX_EPOCHS = 30
#: Accepted values of ``TrainConfig.device`` (Lightning accelerator names).
DEVICES = ("auto", "cpu", "gpu", "cuda", "mps")
#: Training-time augmentations (:attr:`TrainConfig.augment`).
AUGMENTATIONS = ("flip", "photometric")
#: Accepted values of ``TrainConfig.strategy``: ``"auto"`` (one process per device; DDP when
#: ``devices > 1``) or ``"ddp"`` (DistributedDataParallel; Lightning re-runs the command once per
#: extra device, and on CPU the processes talk over the gloo backend).
STRATEGIES = ("auto", "ddp")
#: Records between validation (and test) windows when ``val_stride`` is not given: windows of
#: 64 steps overlap by 56 records, so every record is scored at 8 positions of the window and
#: the few validation episodes of a small dataset give tens of windows instead of a handful.
DEFAULT_VAL_STRIDE = 8
#: Accepted values of ``TrainConfig.precision`` (Lightning precision names).
PRECISIONS = ("32-true", "32", "64-true", "16-mixed", "bf16-mixed", "bf16-true", "16-true")


def _check_int(name: str, value: object, low: int, high: int | None = None, hint: str = "") -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name}={value!r} must be an integer{hint}")
    if value < low or (high is not None and value > high):
        allowed = f">= {low}" if high is None else f"between {low} and {high}"
        raise ConfigError(f"{name}={value} is not allowed; use an integer {allowed}{hint}")


def _check_optional_int(name: str, value: object, low: int) -> None:
    if value is not None:
        _check_int(name, value, low, hint=" (or None for no limit)")


def check_augment(augment: Sequence[str], what: str = "augment=") -> tuple[str, ...]:
    """``augment`` as a tuple if each name is one of :data:`AUGMENTATIONS`, at most once; else
    ``ConfigError`` (``what`` names the setting: ``"augment="``, ``"[train] augment = "``)."""
    names = tuple(augment)
    if any(a not in AUGMENTATIONS for a in names) or len(set(names)) != len(names):
        raise ConfigError(f"{what}{list(names)!r}: give each of {', '.join(AUGMENTATIONS)} at most once")
    return names


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run.

    Attributes:
        model: registered model name (``causalnav.models.MODEL_NAMES``), e.g. ``"ncp"``.
        data: path of a dataset folder written by ``causalnav collect``.
        seed: seeds weights, shuffling and dropout; the same seed gives the same curves.
        epochs: number of epochs, 1 to 30 (the paper's maximum).
        batch_size: windows per optimizer step (paper: 8), over all devices together: with
            ``devices=N`` each process takes ``batch_size / N`` windows of every batch, so the
            protocol (and the number of steps per epoch) does not change with the device count.
        lr: Adam learning rate (paper: 5e-4).
        betas: Adam betas (paper: (0.9, 0.999)).
        window: steps per training window (paper: 64); episodes need ``window + 1`` records.
        stride: records between the starts of consecutive training windows; ``None`` uses the
            dataset's default (1: every record starts a window).
        val_stride: the same for validation and test windows; ``None`` uses
            ``min(window, DEFAULT_VAL_STRIDE)`` (overlapping windows; the value is stored).
        val_fraction: share of episodes held out for validation; ``None`` keeps the split stored
            in the dataset (seeded, by episode).
        test_fraction: share of episodes held out for the test split (the best checkpoint is
            scored on it after training); ``None`` keeps the dataset's split (``0`` in datasets
            written before test splits: no test split).
        in_memory: load the dataset's images into RAM once (small datasets; fastest).
        num_workers: DataLoader worker processes (0 loads in the main process, best on 2 cores).
        out: root folder of runs; the run goes to ``out/<task>-<world>/<model>/seed<k>/``.
        device: ``"auto"``, ``"cpu"``, ``"gpu"``/``"cuda"`` or ``"mps"``.
        devices: number of devices (processes on CPU); more than 1 trains data-parallel (DDP).
        strategy: ``"auto"`` or ``"ddp"`` (see :data:`STRATEGIES`).
        precision: Lightning precision, e.g. ``"32-true"`` or ``"bf16-mixed"``.
        limit_train_batches: at most this many training batches per epoch (smoke runs).
        limit_val_batches: at most this many validation batches per epoch (smoke runs).
        model_overrides: keyword arguments for ``build_model`` (e.g. ``{"units": 32}``).
        threads: ``torch.set_num_threads`` value; ``None`` keeps torch's default.
        deterministic: use deterministic algorithms (``True``), warn only (``"warn"``) or not.
        progress_bar: show a progress bar.
        log_every_n_steps: logging period of the step-level training loss, in steps.
        label: the training labels: ``"displacement"`` (the paper's: the direction of the flown
            motion), ``"expert"`` (the expert's recorded label of each state; dataset format
            2), ``"target"`` (the straight direction to the target from each recorded state)
            or ``"avoid"`` (around what the frame shows: :mod:`causalnav.expert.avoid`, computed
            into the dataset by ``causalnav data relabel``). See :mod:`causalnav.data.windows`.
        extra_data: more dataset folders whose every episode trains beside ``data``'s training
            split (DAgger's rounds); validation and test stay on ``data``'s held-out episodes.
        init_from: a run folder (or checkpoint) whose best weights start the training (warm
            start; the same model and image size); ``None``: fresh weights from ``seed``.
        augment: training-time augmentations, of :data:`AUGMENTATIONS`: ``"flip"`` mirrors
            half the training windows left-right (every frame of a window alike) and negates
            their labels' lateral component; ``"photometric"`` hazes, re-exposes, blurs and adds
            sensor noise to the training windows' images, one draw per window (every frame alike;
            :mod:`causalnav.training.augment`): an ablation of clear-weather training, the data
            stay clear. Both compose (flip first). Drawn from ``(seed, epoch)``, so a resumed run
            draws the same. Validation and test windows are never changed.
    """

    model: str = "ncp"
    data: str = ""
    seed: int = 0
    epochs: int = MAX_EPOCHS
    batch_size: int = 8
    lr: float = 5e-4
    betas: tuple[float, float] = (0.9, 0.999)
    window: int = 64
    stride: int | None = None
    val_stride: int | None = None
    val_fraction: float | None = None
    test_fraction: float | None = None
    in_memory: bool = False
    num_workers: int = 0
    out: str = "runs"
    device: str = "auto"
    devices: int = 1
    strategy: str = "auto"
    precision: str = "32-true"
    limit_train_batches: int | None = None
    limit_val_batches: int | None = None
    model_overrides: Mapping[str, Any] = field(default_factory=dict)
    threads: int | None = None
    deterministic: bool | str = True
    progress_bar: bool = True
    log_every_n_steps: int = 10
    label: str = "displacement"
    extra_data: tuple[str, ...] = ()
    init_from: str | None = None
    augment: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", str(self.data))
        object.__setattr__(self, "out", str(self.out))
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))
        object.__setattr__(self, "model_overrides", dict(self.model_overrides))
        object.__setattr__(self, "extra_data", tuple(str(p) for p in self.extra_data))
        if self.init_from is not None:
            object.__setattr__(self, "init_from", str(self.init_from))
        object.__setattr__(self, "augment", check_augment(self.augment))
        from causalnav.data.windows import check_label_kind

        check_label_kind(self.label)
        if not isinstance(self.model, str) or not self.model:
            raise ConfigError(f"model={self.model!r}; give a registered model name such as 'ncp'")
        if not self.data:
            raise ConfigError("data is empty; give the path of a dataset folder (causalnav collect)")
        _check_int("seed", self.seed, 0)
        _check_int("epochs", self.epochs, 1, MAX_EPOCHS, " (the paper's protocol trains at most 30)")
        _check_int("batch_size", self.batch_size, 1)
        if not isinstance(self.lr, (int, float)) or not math.isfinite(self.lr) or self.lr <= 0:
            raise ConfigError(f"lr={self.lr!r}; use a positive learning rate such as 5e-4")
        if len(self.betas) != 2 or not all(0.0 <= b < 1.0 for b in self.betas):
            raise ConfigError(f"betas={self.betas!r}; give two numbers in [0, 1), e.g. (0.9, 0.999)")
        _check_int("window", self.window, 1)
        _check_optional_int("stride", self.stride, 1)
        _check_optional_int("val_stride", self.val_stride, 1)
        if self.val_stride is None:
            object.__setattr__(self, "val_stride", min(self.window, DEFAULT_VAL_STRIDE))
        if self.val_fraction is not None and (
            not isinstance(self.val_fraction, (int, float)) or not 0.0 < self.val_fraction < 1.0
        ):
            raise ConfigError(
                f"val_fraction={self.val_fraction!r}; use a share strictly between 0 and 1, "
                "e.g. 0.2, or None to keep the dataset's split"
            )
        if self.test_fraction is not None and (
            isinstance(self.test_fraction, bool)
            or not isinstance(self.test_fraction, (int, float)) or not 0.0 <= self.test_fraction < 1.0
        ):
            raise ConfigError(
                f"test_fraction={self.test_fraction!r}; use a share in [0, 1), e.g. 0.2 (0: no "
                "test split), or None to keep the dataset's split"
            )
        if (self.val_fraction or 0.0) + (self.test_fraction or 0.0) >= 1.0:
            raise ConfigError(
                f"val_fraction={self.val_fraction!r} + test_fraction={self.test_fraction!r} "
                "leave no episode for training; make their sum smaller than 1"
            )
        _check_int("num_workers", self.num_workers, 0)
        if self.device not in DEVICES:
            raise ConfigError(f"device={self.device!r}; allowed devices: {', '.join(DEVICES)}")
        _check_int("devices", self.devices, 1)
        if self.strategy not in STRATEGIES:
            raise ConfigError(
                f"strategy={self.strategy!r}; allowed strategies: {', '.join(STRATEGIES)} "
                "(ddp: one process per device, gloo on CPU)"
            )
        if self.batch_size % self.devices:
            raise ConfigError(
                f"batch_size={self.batch_size} windows cannot be shared equally by "
                f"devices={self.devices}; use a batch size divisible by the number of devices "
                f"(e.g. {self.devices * max(1, self.batch_size // self.devices)})"
            )
        if self.precision not in PRECISIONS:
            raise ConfigError(
                f"precision={self.precision!r}; allowed precisions: {', '.join(PRECISIONS)}"
            )
        _check_optional_int("limit_train_batches", self.limit_train_batches, 1)
        _check_optional_int("limit_val_batches", self.limit_val_batches, 1)
        _check_optional_int("threads", self.threads, 1)
        if self.deterministic not in (True, False, "warn"):
            raise ConfigError(f"deterministic={self.deterministic!r}; use True, False or 'warn'")
        _check_int("log_every_n_steps", self.log_every_n_steps, 1)
        try:
            json.dumps(self.model_overrides, allow_nan=False)
        except (TypeError, ValueError) as err:
            raise ConfigError(
                f"model_overrides={self.model_overrides!r} must hold JSON values (numbers, "
                f"strings, lists): {err}"
            ) from err

    @property
    def distributed(self) -> bool:
        """Whether the run trains data-parallel (DDP over ``devices`` processes)."""
        return self.devices > 1 or self.strategy == "ddp"

    @property
    def data_path(self) -> Path:
        """The dataset folder as a ``Path``."""
        return Path(self.data)

    def replace(self, **changes: Any) -> TrainConfig:
        """Return a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; ``TrainConfig.from_dict(c.to_dict()) == c``."""
        d = dataclasses.asdict(self)
        d["betas"] = list(self.betas)
        d["model_overrides"] = dict(self.model_overrides)
        d["extra_data"] = list(self.extra_data)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrainConfig:
        """Build from :meth:`to_dict` output; unknown keys raise ``ConfigError``."""
        check_fields(cls, d)
        kwargs = dict(d)
        if "betas" in kwargs:
            kwargs["betas"] = tuple(kwargs["betas"])
        if "extra_data" in kwargs:
            kwargs["extra_data"] = tuple(kwargs["extra_data"])
        return cls(**kwargs)

    def resume_key(self) -> dict[str, Any]:
        """The settings a resumed run must share with the run it continues.

        Epoch count, batch limits, workers, device, threads and display settings may change
        between an interrupted run and its continuation; everything that shapes the numbers
        may not.
        """
        free = {"epochs", "limit_train_batches", "limit_val_batches", "num_workers", "out",
                "device", "devices", "strategy", "threads", "progress_bar", "log_every_n_steps",
                "data", "in_memory", "extra_data", "init_from"}
        return {k: v for k, v in self.to_dict().items() if k not in free}
