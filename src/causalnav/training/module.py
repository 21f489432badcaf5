"""`PolicyModule`: the Lightning module that trains one :class:`~causalnav.models.Policy`.

Training follows the paper: negative cosine similarity between the predicted and the expert's
direction, Adam. The module keeps the per-epoch history (epoch -1 is the untrained model) and
stores it, with the run's metadata, in every checkpoint under the key ``"causalnav"``.

Every validation and test batch is also scored for two pilots that ignore their images: the best
constant direction fitted on the training windows (:mod:`causalnav.training.baselines`) and
"straight ahead", with the same loss on the same windows, so the model's numbers always stand
beside theirs. After training, the best checkpoint is scored on the test split
(:attr:`PolicyModule.test_result`).

Randomness per epoch is re-derived from ``(seed, epoch)`` (and the process rank under DDP) at the
start of each training epoch (dropout) and in the sampler (shuffling), so a run resumed from
``last.ckpt`` after epoch k continues exactly like the uninterrupted run.
"""

from __future__ import annotations

import math
import time
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch
from lightning.pytorch.trainer.states import TrainerFn

from causalnav.errors import ConfigError
from causalnav.models import Policy
from causalnav.models.run import CKPT_KEY
from causalnav.training.augment import photometric
from causalnav.training.baselines import STRAIGHT_AHEAD, constant_directions
from causalnav.training.config import TrainConfig
from causalnav.training.losses import cosine_terms

#: ``epoch`` value of the history entry of the untrained model.
UNTRAINED_EPOCH = -1
#: Sub-stream ids of the per-epoch seeds.
DROPOUT_STREAM = 1
SHUFFLE_STREAM = 2
AUGMENT_STREAM = 3


def flip_windows(images: torch.Tensor, labels: torch.Tensor, which: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mirror the windows ``which`` (bool ``(B,)``) left-right: ``images (B, T, 3, H, W)``
    flipped along W, ``labels (B, T, 3)`` (heading frame: x forward, y left, z up) with y negated."""
    mask = which.to(images.device)
    images = torch.where(mask[:, None, None, None, None], images.flip(-1), images)
    sign = torch.tensor([1.0, -1.0, 1.0], dtype=labels.dtype, device=labels.device)
    labels = torch.where(mask[:, None, None], labels * sign, labels)
    return images, labels


def epoch_seed(seed: int, epoch: int, stream: int, rank: int = 0) -> int:
    """A 63-bit seed for ``(seed, epoch, stream)`` (and ``rank`` > 0 of a data-parallel run),
    independent of any global state."""
    entropy = [seed, epoch, stream] + ([rank] if rank else [])
    return int(np.random.SeedSequence(entropy).generate_state(2, np.uint64)[0] >> 1)


class NonFiniteLossError(ConfigError):
    """The training loss became NaN or infinite; training stopped, the last good checkpoint stays."""


class PolicyModule(pl.LightningModule):
    """Lightning wrapper of a policy.

    Args:
        config: the run's settings (loss, optimizer, seed).
        policy: the network, ``images (B, T, 3, H, W) -> directions (B, T, 3)``.
        meta: JSON-able run metadata (model name and config, image size, dataset info, code
            version, run folder; ``meta["constant"]["direction"]``, the best constant direction
            fitted on the training windows) stored in each checkpoint beside the history.
    """

    def __init__(self, config: TrainConfig, policy: Policy, meta: dict[str, Any]) -> None:
        super().__init__()
        self.config = config
        self.policy = policy
        self.meta = dict(meta)
        #: One dict per finished epoch: epoch, train_loss, val_loss, windows, seconds, ...
        self.history: list[dict[str, Any]] = []
        #: After :meth:`~lightning.pytorch.Trainer.test`: test_loss, test_windows and the
        #: constants' losses on the same windows; None before (or without a test split).
        self.test_result: dict[str, Any] | None = None
        constant = self.meta.get("constant", {}).get("direction", STRAIGHT_AHEAD)
        self._constants = {
            "constant": torch.tensor(constant, dtype=torch.float32),
            "straight": torch.tensor(STRAIGHT_AHEAD, dtype=torch.float32),
        }
        self._augment_generator = torch.Generator().manual_seed(
            epoch_seed(config.seed, 0, AUGMENT_STREAM))  # re-seeded at every epoch's start
        self._reset_train_totals()
        self._reset_val_totals()
        self._epoch_start = time.perf_counter()
        self._train_seconds = 0.0
        self._windows_per_s = math.nan

    # -- forward and loss ------------------------------------------------------------------------

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """``images (B, T, 3, H, W)`` in [0, 1] -> ``directions (B, T, 3)``."""
        directions, _ = self.policy(images)
        return directions

    def _terms(self, batch: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        images, labels = batch
        directions = self(images)
        return cosine_terms(directions.float(), labels.float())

    def training_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> torch.Tensor:
        if "flip" in self.config.augment:
            images, labels = batch
            which = torch.rand(images.shape[0], generator=self._augment_generator) < 0.5
            batch = flip_windows(images, labels, which)
        if "photometric" in self.config.augment:
            images, labels = batch
            batch = (photometric(images, self._augment_generator), labels)
        total, count = self._terms(batch)
        loss = total / count.clamp_min(1.0)
        if not torch.isfinite(loss):
            self._stop_on_bad_loss(loss, batch_idx)
        windows = batch[0].shape[0]
        self._train_sum += float(total.detach())
        self._train_count += float(count)
        self._train_windows += windows
        self.log("train_loss", loss, on_step=True, on_epoch=False, prog_bar=True, batch_size=windows)
        return loss

    def on_train_batch_end(self, outputs: Any, batch: Any, batch_idx: int) -> None:
        if batch_idx == 0:  # throughput is timed from the end of the first (warm-up) batch
            self._first_batch_end, self._first_batch_windows = time.perf_counter(), self._train_windows

    def validation_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        self._score(batch)

    def test_step(self, batch: tuple[torch.Tensor, torch.Tensor], batch_idx: int) -> None:
        self._score(batch)

    def _score(self, batch: tuple[torch.Tensor, torch.Tensor]) -> None:
        """Add the model's and the constants' loss terms of one evaluation batch."""
        total, count = self._terms(batch)
        self._val_sum += float(total)
        self._val_count += float(count)
        self._val_windows += batch[0].shape[0]
        labels = batch[1].float()
        for name, direction in self._constants.items():
            c_total, _ = cosine_terms(constant_directions(labels, direction), labels)
            self._const_sums[name] += float(c_total)

    def on_fit_start(self) -> None:
        # how the processes talk (gloo on CPU, nccl on CUDA), recorded in the summary
        dist = torch.distributed
        initialized = dist.is_available() and dist.is_initialized()
        self.meta["backend"] = str(dist.get_backend()) if initialized else None

    def optimizer_step(self, *args: Any, **kwargs: Any) -> None:
        super().optimizer_step(*args, **kwargs)
        self.policy.apply_constraints()  # e.g. the LTC's clipping without implicit constraints

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.policy.parameters(), lr=self.config.lr, betas=self.config.betas)

    def _stop_on_bad_loss(self, loss: torch.Tensor, batch_idx: int) -> None:
        last = [h for h in self.history if h["epoch"] != UNTRAINED_EPOCH]
        kept = (
            f"the last good checkpoint is {self.meta.get('run_dir', '.')}/last.ckpt "
            f"(after epoch {last[-1]['epoch']})" if last
            else "no epoch had finished, so there is no checkpoint"
        )
        raise NonFiniteLossError(
            f"training loss became {float(loss.detach())} at epoch {self.current_epoch}, batch "
            f"{batch_idx} (global step {self.global_step}); training stopped and {kept}. "
            f"Lower the learning rate (lr={self.config.lr}), use precision '32-true' "
            f"(now {self.config.precision!r}), or check the dataset for broken records"
        )

    # -- per-epoch bookkeeping -------------------------------------------------------------------

    def _reset_train_totals(self) -> None:
        self._train_sum, self._train_count, self._train_windows = 0.0, 0.0, 0
        self._first_batch_end, self._first_batch_windows = math.nan, 0

    def _reset_val_totals(self) -> None:
        self._val_sum, self._val_count, self._val_windows = 0.0, 0.0, 0
        self._const_sums = dict.fromkeys(self._constants, 0.0)

    def on_train_epoch_start(self) -> None:
        # Dropout's stream depends only on (seed, epoch) and, under DDP, the rank (so the
        # processes draw different masks): an interrupted run resumes identically.
        rank = self.trainer.global_rank if self.trainer.world_size > 1 else 0
        torch.manual_seed(epoch_seed(self.config.seed, self.current_epoch, DROPOUT_STREAM, rank))
        self._augment_generator = torch.Generator().manual_seed(
            epoch_seed(self.config.seed, self.current_epoch, AUGMENT_STREAM, rank))
        self._reset_train_totals()
        self._epoch_start = time.perf_counter()

    def on_validation_epoch_start(self) -> None:
        self._reset_val_totals()
        if self._fitting:
            now = time.perf_counter()
            self._train_seconds = now - self._epoch_start
            warm_windows = self._train_windows - self._first_batch_windows
            if warm_windows > 0:
                self._windows_per_s = warm_windows / (now - self._first_batch_end)
            else:
                self._windows_per_s = self._train_windows / max(self._train_seconds, 1e-9)

    def _reduced(self, *values: float) -> list[float]:
        """Sums over all processes (data-parallel training); the values themselves otherwise."""
        dtype = torch.float32 if self.device.type == "mps" else torch.float64
        totals = torch.tensor(values, dtype=dtype, device=self.device)
        return [float(v) for v in self.trainer.strategy.reduce(totals, reduce_op="sum")]

    def _evaluation(self, prefix: str) -> dict[str, Any]:
        """The reduced sums of an evaluation pass: ``{prefix}_loss``, ``{prefix}_windows``,
        ``{prefix}_labels`` and ``constant_{prefix}_loss``, ``straight_{prefix}_loss``."""
        names = list(self._const_sums)
        loss_sum, count, windows, *const = self._reduced(
            self._val_sum, self._val_count, self._val_windows,
            *(self._const_sums[n] for n in names))
        result: dict[str, Any] = {f"{prefix}_loss": loss_sum / max(count, 1.0),
                                  f"{prefix}_windows": int(windows), f"{prefix}_labels": int(count)}
        for name, value in zip(names, const, strict=True):
            result[f"{name}_{prefix}_loss"] = value / max(count, 1.0)
        return result

    def on_test_epoch_start(self) -> None:
        self._reset_val_totals()

    def on_test_epoch_end(self) -> None:
        self.test_result = self._evaluation("test")
        self.log("test_loss", self.test_result["test_loss"])

    def on_validation_epoch_end(self) -> None:
        if self.trainer.sanity_checking:
            return
        evaluation = self._evaluation("val")
        val_loss, val_windows = evaluation["val_loss"], evaluation["val_windows"]
        constants = {k: v for k, v in evaluation.items() if k.endswith("_val_loss")}
        self.log("val_loss", val_loss, prog_bar=True)
        if not self._fitting:  # trainer.validate() before fit: the untrained model
            self._record({"epoch": UNTRAINED_EPOCH, "train_loss": math.nan, "val_loss": val_loss,
                          "train_windows": 0, "val_windows": int(val_windows),
                          "train_seconds": 0.0, "windows_per_s": math.nan, **constants})
            return
        train_sum, train_count, train_windows = self._reduced(
            self._train_sum, self._train_count, self._train_windows)
        train_loss = train_sum / max(train_count, 1.0)
        self.log("train_loss_epoch", train_loss)
        self._record({
            "epoch": int(self.current_epoch), "train_loss": train_loss, "val_loss": val_loss,
            "train_windows": int(train_windows), "val_windows": int(val_windows),
            "train_seconds": self._train_seconds,
            "windows_per_s": self._windows_per_s * self.trainer.world_size, **constants,
        })

    @property
    def _fitting(self) -> bool:
        return self.trainer.state.fn == TrainerFn.FITTING

    def _record(self, entry: dict[str, Any]) -> None:
        self.history = [h for h in self.history if h["epoch"] != entry["epoch"]] + [entry]
        self.history.sort(key=lambda h: h["epoch"])

    # -- checkpoints -----------------------------------------------------------------------------

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint[CKPT_KEY] = {**self.meta, "train_config": self.config.to_dict(),
                                "history": [dict(h) for h in self.history]}

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self._trainer is not None and self._trainer.state.fn == TrainerFn.TESTING:
            return  # scoring the best checkpoint keeps the history of the whole run
        stored = checkpoint.get(CKPT_KEY, {})
        self.history = [dict(h) for h in stored.get("history", [])]
