"""Writing a file so that a reader never sees half of it: write a temporary file beside it, then
rename it over the target (``os.replace`` is atomic on one file system).

Shared by every stage (the run files, the evaluation records, the dataset manifest, the
reproduce timings); it imports no stage.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any


def write_atomic(path: str | os.PathLike[str], data: str | bytes, *, durable: bool = False) -> Path:
    """Write ``data`` (text, written as given with no newline translation, UTF-8; or bytes) to
    ``path`` atomically and return ``path``.

    The temporary file is ``<name>.tmp<pid>`` in the same folder, removed when the write fails.
    ``durable=True`` also flushes the file to disk (``fsync``) before the rename, so the new
    content survives a power cut once this returns.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    try:
        if isinstance(data, bytes):
            f = open(tmp, "wb")
        else:
            f = open(tmp, "w", encoding="utf-8", newline="")
        with f:
            f.write(data)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


def write_csv(path: str | os.PathLike[str], columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> Path:
    """``rows`` (dicts keyed by ``columns``) as a CSV file with a header line, written atomically
    (a reader never sees half a table); return its path."""
    import csv
    import io

    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(columns))
    writer.writeheader()
    writer.writerows(rows)
    return write_atomic(path, text.getvalue())
