"""causalnav.report: the report of a reproduction (Markdown and self-contained HTML), its
figures, and the findings written by code from the numbers."""

from __future__ import annotations

from causalnav.report.build import build_report
from causalnav.report.findings import VERDICTS, Finding

__all__ = ["VERDICTS", "Finding", "build_report"]
