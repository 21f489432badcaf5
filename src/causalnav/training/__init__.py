"""causalnav.training: the paper's training protocol, checkpoints and validation tables.

``train(TrainConfig) -> run folder`` (``best.ckpt``, ``last.ckpt``, ``config.json``,
``metrics.csv``, ``summary.json``, logs); ``load_policy(run_dir_or_ckpt) -> Policy`` in eval
mode; ``build_validation_table(runs_dir)`` for the paper's Tables 1-3.
"""

from causalnav.models.run import checkpoint_meta, load_policy, load_run
from causalnav.training.config import TrainConfig
from causalnav.training.datamodule import DatasetInfo, read_dataset_info
from causalnav.training.loop import run_dir_for, train
from causalnav.training.losses import cosine_loss, cosine_terms
from causalnav.training.module import NonFiniteLossError, PolicyModule
from causalnav.training.validation_table import ValidationTable, build_validation_table

__all__ = [
    "DatasetInfo",
    "NonFiniteLossError",
    "PolicyModule",
    "TrainConfig",
    "ValidationTable",
    "build_validation_table",
    "checkpoint_meta",
    "cosine_loss",
    "cosine_terms",
    "load_policy",
    "load_run",
    "read_dataset_info",
    "run_dir_for",
    "train",
]
