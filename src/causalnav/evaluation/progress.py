"""Progress bar of an evaluation: trials flown / total, success so far, trials/min, ETA (rich)."""

from __future__ import annotations

import time
from types import TracebackType
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn


class EvalProgress:
    """``with EvalProgress(total, done) as p: p.update(record)``; silent when not ``enabled``."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True) -> None:
        self.total, self.done, self.flown, self.successes = total, done, 0, 0
        self.enabled = enabled
        self._start = time.perf_counter()
        self._progress: Progress | None = None
        self._task: Any = None

    @property
    def trials_per_min(self) -> float:
        return 60.0 * self.flown / max(time.perf_counter() - self._start, 1e-9)

    def __enter__(self) -> EvalProgress:
        self._start = time.perf_counter()
        if self.enabled:
            self._progress = Progress(
                TextColumn("[bold]evaluate"), BarColumn(),
                TextColumn("{task.completed:.0f}/{task.total:.0f} trials"),
                TextColumn("success {task.fields[rate]}"),
                TextColumn("{task.fields[tpm]:.1f}/min"), TextColumn("ETA"), TimeRemainingColumn(),
            )
            self._progress.__enter__()
            self._task = self._progress.add_task("evaluate", total=self.total, completed=self.done,
                                                 rate="-", tpm=0.0)
        return self

    def update(self, record: dict[str, Any]) -> None:
        """Count one finished trial record (``success``)."""
        self.done += 1
        self.flown += 1
        self.successes += bool(record.get("success"))
        if self._progress is not None:
            rate = f"{100 * self.successes / self.flown:.0f}% of {self.flown}"
            self._progress.update(self._task, completed=self.done, rate=rate, tpm=self.trials_per_min)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.__exit__(exc_type, exc, tb)
