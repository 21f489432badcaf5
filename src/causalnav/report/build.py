"""The report of a reproduction: one Markdown file and its self-contained HTML twin.

:func:`build_report` reads what the stages wrote under a results folder (see
:mod:`causalnav.reproduce.pipeline`) and writes ``report/report.md`` (figures as files in
``report/figures/``) and ``report/report.html`` (the same text, every figure embedded, so the
one file can be mailed or archived). Sections: setup (preset, versions, machine, time per
stage), worlds and weathers, the validation tables, the closed-loop tables with their chart,
what the networks look at (saliency, attention, causal coefficients), interventions, and the
findings, written by :mod:`causalnav.report.findings` from the numbers.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import os
import platform
import re
import time
from pathlib import Path

from causalnav.errors import DataError

REPORT_DIR, FIGURES = "report", "figures"
CSS = """
body{font-family:-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;max-width:1180px;margin:2em auto;
padding:0 1.2em;color:#1d2430;line-height:1.45}
h1{border-bottom:3px solid #c0392b;padding-bottom:.2em}h2{margin-top:2em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:1em 0;font-size:.86em;display:block;overflow-x:auto}
th,td{border:1px solid #d5d9e0;padding:.3em .55em;text-align:left;white-space:nowrap}
th{background:#f3f5f8}tr:nth-child(even) td{background:#fafbfc}
img{max-width:100%;border:1px solid #e3e6ea;margin:.4em 0}code,pre{background:#f5f6f8;border-radius:3px}
pre{padding:.8em;overflow-x:auto;font-size:.85em}.verdict{font-weight:bold}
blockquote{border-left:4px solid #c0392b;margin:1em 0;padding:.2em 1em;background:#fdf3f2}
"""


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    import causalnav

    out = {"causalnav": causalnav.code_version(), "python": platform.python_version()}
    for pkg in ("torch", "mujoco", "lightning", "numpy", "gymnasium", "ncps", "zarr"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "-"
    return out


def _machine() -> dict[str, str]:
    import torch

    mem = ""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
        mem = f"{pages * size / 2**30:.0f} GiB"
    except (ValueError, OSError, AttributeError):
        pass
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "none"
    return {"platform": platform.platform(), "processor": platform.machine(),
            "cpus": str(os.cpu_count()), "memory": mem, "gpu": gpu}


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def _demote(markdown: str, levels: int = 1) -> str:
    """Headings one level down (a stage's own Markdown inside a report section)."""
    return re.sub(r"^(#+)", lambda m: m.group(1) + "#" * levels, markdown, flags=re.M)


class Report:
    """Accumulates Markdown and the figures it references."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.figures = root / FIGURES
        self.figures.mkdir(parents=True, exist_ok=True)
        self.parts: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text.strip() + "\n")

    def figure(self, source: Path, caption: str, name: str | None = None) -> None:
        """Copy ``source`` (a PNG) into the figures folder and reference it."""
        target = self.figures / (name or source.name)
        if source.resolve() != target.resolve():
            target.write_bytes(source.read_bytes())
        self.add(f"![{caption}]({FIGURES}/{target.name})\n\n*{caption}*")

    def markdown(self) -> str:
        return "\n".join(self.parts)

    def html(self, title: str) -> str:
        import markdown

        body = markdown.markdown(self.markdown(), extensions=["tables", "fenced_code"])

        def embed(match: re.Match[str]) -> str:
            path = self.root / match.group(1)
            if not path.is_file():
                return match.group(0)
            data = base64.b64encode(path.read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'

        body = re.sub(r'src="(figures/[^"]+\.png)"', embed, body)
        return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}"
                f"</title><style>{CSS}</style></head><body>\n{body}\n</body></html>\n")


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def build_report(results: Path, seconds: dict[str, float] | None = None,
                 total_seconds: dict[str, float] | None = None) -> Path:
    """Write ``results/report/report.md`` and ``report.html``; return the HTML file."""
    from causalnav.report import sections

    results = Path(results)
    if not results.is_dir():
        raise DataError(f"{results} is not a results folder; run causalnav reproduce --out {results}")
    timings = json.loads((results / "timings.json").read_text()) if (results / "timings.json").is_file() else {}
    seconds = seconds if seconds is not None else (timings.get("runs") or [{}])[-1].get("seconds", {})
    total_seconds = total_seconds if total_seconds is not None else timings.get("total_seconds", {})
    report = Report(results / REPORT_DIR)
    preset_text = (results / "preset.toml").read_text() if (results / "preset.toml").is_file() else ""
    name = re.search(r'^name = "([^"]+)"', preset_text, flags=re.M)
    title = f"causalnav reproduction: preset {name.group(1) if name else '?'}"
    report.add(f"# {title}\n\nCausal navigation by continuous-time neural networks (Vorbach et al., "
               "NeurIPS 2021), reproduced on causalnav's embedded MuJoCo simulator. Written "
               f"{time.strftime('%Y-%m-%d %H:%M')} from the folders under `{results}`; every number "
               "below comes from them, and every finding is computed from those numbers.")
    findings = sections.findings(results)
    summary = _table(["claim of the paper", "our results"], [[f.claim, f"**{f.verdict}**"] for f in findings])
    report.add("## Findings\n\nWritten by the code from the tables below: two success rates are told "
               "apart only when the 95% interval of their difference excludes 0 (Newcombe's, from the "
               "Wilson intervals), two attention scores only when their 95% intervals do not overlap."
               "\n\n" + summary + "\n\n" + "\n\n".join(f.markdown() for f in findings))
    report.add("## Setup\n\n```toml\n" + preset_text.strip() + "\n```")
    report.add("**Versions**\n\n" + _table(["package", "version"], [[k, v] for k, v in _versions().items()]))
    report.add("**Machine**\n\n" + _table(["", ""], [[k, v] for k, v in _machine().items()]))
    stage_rows = [[k, f"{seconds.get(k, 0.0):.0f} s", f"{total_seconds.get(k, 0.0):.0f} s"]
                  for k in ("collect", "train", "validation", "evaluate", "analysis", "report")
                  if k in seconds or k in total_seconds]
    stage_rows.append(["all", f"{sum(seconds.values()):.0f} s", f"{sum(total_seconds.values()):.0f} s"])
    report.add("**Time per stage** (this run; all runs into this folder, when it was resumed)\n\n"
               + _table(["stage", "this run", "all runs"], stage_rows))
    sections.worlds(report, results)
    sections.validation(report, results)
    sections.closed_loop(report, results)
    sections.analysis(report, results)
    out = results / REPORT_DIR
    (out / "report.md").write_text(report.markdown())
    path = out / "report.html"
    path.write_text(report.html(title))
    return path
