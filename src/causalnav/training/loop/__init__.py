"""The training loop: :func:`train` and the files it writes into a run folder."""

from causalnav.training.loop.train import run_dir_for, train

__all__ = ["run_dir_for", "train"]
