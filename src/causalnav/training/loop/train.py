"""`train(TrainConfig) -> run folder`: one seeded, resumable training run with Lightning.

The run folder is ``<out>/<task>-<world>/<model>/seed<k>/`` (task and world from the dataset's
manifest) and holds ``best.ckpt``, ``last.ckpt``, ``config.json``, ``metrics.csv``,
``summary.json`` and the TensorBoard (``tensorboard/``) and CSV (``logs/``) logs. Running the
same config again with the same ``out`` resumes from ``last.ckpt``; a run resumed after an
epoch ends with exactly the weights of an uninterrupted run. After the last epoch the best
checkpoint is scored on the dataset's held-out test split, beside the best constant direction.

With ``devices > 1`` (or ``strategy="ddp"``) Lightning starts one process per device by running
the same command again (so call :func:`train` from a script or the CLI, not from a notebook);
on CPU they talk over gloo. Only rank 0 writes the run's files; checkpoints and resuming work as
with one process.
"""

from __future__ import annotations

import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from lightning.pytorch.strategies import DDPStrategy, Strategy

from causalnav import code_version
from causalnav.errors import ConfigError
from causalnav.models import build_model
from causalnav.models.registry import get_model_spec
from causalnav.training.baselines import fit_constant
from causalnav.training.checkpoints import BEST, LAST, check_resume, checkpoint_meta
from causalnav.training.config import TrainConfig
from causalnav.training.datamodule import DatasetInfo, WindowDataModule, read_dataset_info
from causalnav.training.loop.run_files import (
    RunFilesWriter,
    is_writer,
    write_config,
    write_summary,
)
from causalnav.training.module import PolicyModule

LOG_DIRS = ("tensorboard", "logs")


def run_dir_for(config: TrainConfig, info: DatasetInfo) -> Path:
    """``<out>/<task>-<world>/<model>/seed<k>``."""
    return Path(config.out) / f"{info.task}-{info.world}" / config.model / f"seed{config.seed}"


def _accelerator(device: str) -> str:
    return "gpu" if device == "cuda" else device


def _strategy(config: TrainConfig) -> str | Strategy:
    if not config.distributed:
        return "auto"
    # Lightning picks the process group backend: nccl on CUDA devices, gloo on CPU
    return DDPStrategy(start_method="popen")


def _trainer(config: TrainConfig, run_dir: Path, callbacks: Sequence[pl.Callback]) -> pl.Trainer:
    checkpoint = ModelCheckpoint(
        dirpath=run_dir, filename="best", monitor="val_loss", mode="min", save_top_k=1,
        save_last=True, enable_version_counter=False, auto_insert_metric_name=False,
    )
    loggers = [
        TensorBoardLogger(save_dir=run_dir, name="tensorboard", version="", default_hp_metric=False),
        CSVLogger(save_dir=run_dir, name="logs"),  # logs/version_<attempt>/metrics.csv
    ]
    return pl.Trainer(
        accelerator=_accelerator(config.device), devices=config.devices,
        strategy=_strategy(config),
        # the data module shards batches itself (EpochShuffleSampler, ShardSampler)
        use_distributed_sampler=False,
        precision=config.precision,  # type: ignore[arg-type]
        max_epochs=config.epochs, deterministic=config.deterministic,  # type: ignore[arg-type]
        limit_train_batches=config.limit_train_batches or 1.0,
        limit_val_batches=config.limit_val_batches or 1.0,
        limit_test_batches=config.limit_val_batches or 1.0,
        num_sanity_val_steps=0, log_every_n_steps=config.log_every_n_steps,
        enable_progress_bar=config.progress_bar, enable_model_summary=False,
        callbacks=[RunFilesWriter(run_dir, config.epochs), *callbacks, checkpoint],
        logger=loggers, default_root_dir=run_dir,
    )


def _warm_start(policy: Any, config: TrainConfig) -> None:
    """Load the best weights of the run ``config.init_from`` into ``policy`` (the same model and
    image size, else ``ConfigError``)."""
    from causalnav.models import load_run

    assert config.init_from is not None
    run = load_run(config.init_from, model=config.model, image_size=int(policy.config.image_size))
    if run.policy.config.to_dict() != policy.config.to_dict():
        raise ConfigError(f"--init-from {config.init_from} holds a {config.model} with other "
                          f"settings ({run.policy.config.to_dict()}); warm-start from a run of "
                          "the same model settings")
    policy.load_state_dict(run.policy.state_dict())


def train(config: TrainConfig, *, callbacks: Sequence[pl.Callback] = ()) -> Path:
    """Train ``config.model`` on ``config.data``; return the run folder.

    Resumes from the run folder's ``last.ckpt`` when there is one (``ConfigError`` when that
    checkpoint belongs to another model, image size, dataset or setting). Before the first epoch
    the untrained model is validated (epoch -1 in ``metrics.csv``); after the last one the best
    checkpoint is scored on the test split (``test_loss`` in ``summary.json``; rerunning a
    finished run only does this again). ``callbacks`` are extra Lightning callbacks. Raises
    ``ConfigError`` for an unknown model, ``DataError`` for a path that is not a dataset or
    whose episodes are shorter than ``window + 1`` records, and
    :class:`~causalnav.training.module.NonFiniteLossError` when the loss stops being finite.
    """
    from causalnav.data.reader import open_dataset

    get_model_spec(config.model)  # unknown model name -> ConfigError listing the known ones
    # decode and check every episode once, before the first epoch: a corrupt one is skipped
    # with a CorruptEpisodeWarning here instead of failing a read in the middle of an epoch
    dataset = open_dataset(config.data, verify="full")
    info = read_dataset_info(dataset, config.val_fraction, config.test_fraction)
    info.check_window(config.window)
    run_dir = run_dir_for(config, info)
    last = run_dir / LAST
    resuming = last.is_file()

    if config.threads is not None:
        torch.set_num_threads(config.threads)
    deterministic_before = (torch.are_deterministic_algorithms_enabled(),
                            torch.is_deterministic_algorithms_warn_only_enabled())
    pl.seed_everything(config.seed, workers=True, verbose=False)
    policy = build_model(config.model, info.image_size, **config.model_overrides)
    if config.init_from is not None and not resuming:
        _warm_start(policy, config)
    datamodule = WindowDataModule(config, info, dataset)
    splits = datamodule.describe()
    meta: dict[str, Any] = {
        "model": config.model, "image_size": info.image_size,
        "model_config": policy.config.to_dict(), "dataset": info.to_dict(),
        "code_version": code_version(), "run_dir": str(run_dir),
        "parameters": policy.num_parameters(),
        "torch_version": str(torch.__version__), "lightning_version": str(pl.__version__),
        "splits": splits, "constant": fit_constant(datamodule.train_set),
        "label": config.label,
        "extra_datasets": [read_dataset_info(p).to_dict() for p in config.extra_data],
        "init_from": config.init_from,
    }
    if resuming:
        check_resume(checkpoint_meta(last), {
            "model": config.model, "image_size": info.image_size,
            "model_config": meta["model_config"], "dataset_id": info.dataset_id,
            "resume_key": config.resume_key(),
        }, last)

    try:
        with warnings.catch_warnings():
            # the run folder already holds config.json (and last.ckpt when resuming): expected
            warnings.filterwarnings("ignore", message=r"Checkpoint directory .* is not empty")
            # short smoke runs have fewer batches than the logging period: nothing to fix there
            warnings.filterwarnings("ignore", message=r"The number of training batches")
            # Lightning 2.6 with torch 2.13 warns about its own use of torch's pytree API
            warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\)")
            # under DDP the logged losses are already summed over the processes (_reduced)
            warnings.filterwarnings("ignore", message=r"It is recommended to use `self.log\(")
            trainer = _trainer(config, run_dir, callbacks)
            meta["world_size"] = int(trainer.world_size)
            module = PolicyModule(config, policy, meta)
            if is_writer(trainer):  # rank 0 only (the other processes' rank is known by now)
                if not resuming:  # logs of an attempt that died before its first checkpoint
                    for name in LOG_DIRS:
                        shutil.rmtree(run_dir / name, ignore_errors=True)
                run_dir.mkdir(parents=True, exist_ok=True)
                write_config(run_dir, {"train": config.to_dict(), "model": meta["model_config"],
                                       "dataset": info.to_dict(), "splits": splits,
                                       "code_version": meta["code_version"]})
            if not resuming:
                trainer.validate(module, datamodule=datamodule, verbose=False)
            trainer.fit(module, datamodule=datamodule, ckpt_path=str(last) if resuming else None)
            if datamodule.test_set is not None and (run_dir / BEST).is_file():
                # the best checkpoint (chosen on validation) on episodes it never saw
                trainer.test(module, datamodule=datamodule, ckpt_path=str(run_dir / BEST),
                             verbose=False)
    finally:
        torch.use_deterministic_algorithms(deterministic_before[0],
                                           warn_only=deterministic_before[1])
    if is_writer(trainer):
        write_summary(run_dir, module, config.epochs)
    return run_dir
