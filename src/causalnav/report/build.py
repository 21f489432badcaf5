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

import csv
import json
import os
import platform
import re
import time
from pathlib import Path

from causalnav.errors import DataError
from causalnav.report import sections
from causalnav.report.document import REPORT_DIR, Report, table
from causalnav.report.ood import ood_section, ood_table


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


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def build_report(results: Path, seconds: dict[str, float] | None = None,
                 total_seconds: dict[str, float] | None = None) -> Path:
    """Write ``results/report/report.md`` and ``report.html``; return the HTML file."""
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
               f"NeurIPS 2021), reproduced on causalnav's MuJoCo simulator; written "
               f"{time.strftime('%Y-%m-%d %H:%M')} by the code from the folders under `{results}`.")
    closed = sections.closed_loop_table(results)
    dagger = sections.dagger_folders(results)  # read once: the findings and the sections share them
    ood = ood_table(results)
    findings = sections.findings(results, closed, dagger, ood)
    sections.glance(report, findings, closed)
    report.add("## Findings: the evidence for each verdict\n\nPilots flown on the same starts are "
               "compared start by start (Newcombe's paired interval, McNemar's exact test; Newcombe's "
               "unpaired interval where the trial seeds differ, marked so). A claim over several "
               "cells is judged on the difference pooled over them (Cochran-Mantel-Haenszel, one "
               "stratum per start), a claim about every cell cell by cell with Holm's correction; "
               "attention scores are compared frame by frame on the frames both runs scored. Open "
               "a claim to see its evidence.\n\n" + "\n\n".join(f.markdown() for f in findings))
    report.add("## Setup\n\n```toml\n" + preset_text.strip() + "\n```")
    report.add("**Versions**\n\n" + table(["package", "version"], [[k, v] for k, v in _versions().items()]))
    report.add("**Machine**\n\n" + table(["", ""], [[k, v] for k, v in _machine().items()]))
    stage_rows = [[k, f"{seconds.get(k, 0.0):.0f} s", f"{total_seconds.get(k, 0.0):.0f} s"]
                  for k in dict.fromkeys([*total_seconds, *seconds])]  # in the order the stages ran
    stage_rows.append(["all", f"{sum(seconds.values()):.0f} s", f"{sum(total_seconds.values()):.0f} s"])
    report.add("**Time per stage** (this run; all runs into this folder, when it was resumed)\n\n"
               + table(["stage", "this run", "all runs"], stage_rows))
    sections.worlds(report, results)
    sections.validation(report, results)
    sections.closed_loop(report, results, closed)
    if ood is not None:
        ood_section(report, results, ood)
    sections.recover(report, results, dagger)
    sections.analysis(report, results)
    out = results / REPORT_DIR
    (out / "report.md").write_text(report.markdown())
    path = out / "report.html"
    path.write_text(report.html(title))
    return path
