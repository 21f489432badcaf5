"""Progress bar of a collection: episodes kept / attempted, records/s, ETA (rich)."""

from __future__ import annotations

import time
from types import TracebackType
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn


class CollectProgress:
    """``with CollectProgress(total, done) as p: p.update(result)``; silent when not ``enabled``.

    Counts: ``kept`` slots (including ``done`` ones from an earlier run), ``attempted`` episodes
    flown in this run, ``records`` kept in this run; ``records_per_s`` over this run's wall time.
    """

    def __init__(self, total: int, done: int = 0, enabled: bool = True) -> None:
        self.total, self.kept, self.attempted, self.records = total, done, 0, 0
        self.enabled = enabled
        self._start = time.perf_counter()
        self._progress: Progress | None = None
        self._task: Any = None

    @property
    def records_per_s(self) -> float:
        """Kept records per second of this run."""
        return self.records / max(time.perf_counter() - self._start, 1e-9)

    def __enter__(self) -> CollectProgress:
        self._start = time.perf_counter()
        if self.enabled:
            self._progress = Progress(
                TextColumn("[bold]collect"), BarColumn(),
                TextColumn("kept {task.fields[kept]}/{task.total:.0f}"),
                TextColumn("attempted {task.fields[attempted]}"),
                TextColumn("{task.fields[rps]:.0f} records/s"),
                TextColumn("ETA"), TimeRemainingColumn(),
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(
                "collect", total=self.total, completed=self.kept, kept=self.kept,
                attempted=0, rps=0.0,
            )
        return self

    def update(self, result: Any) -> None:
        """Count one slot result (``.entry`` or ``None``, ``.reasons``)."""
        self.attempted += len(result.reasons)
        if result.entry is not None:
            self.kept += 1
            self.records += result.entry.length
        if self._progress is not None:
            self._progress.update(self._task, completed=self.kept, kept=self.kept,
                                  attempted=self.attempted, rps=self.records_per_s)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.__exit__(exc_type, exc, tb)
