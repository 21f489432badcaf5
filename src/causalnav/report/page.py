"""A results page for the documentation site: the tables of a reproduction, as the code wrote them.

:func:`results_page` reads a results folder (see :mod:`causalnav.reproduce.pipeline`) and returns
one Markdown page: which folder, preset and code made it, the closed-loop success per cell flown
(the headline), the paper's claims with our verdicts, Table 4 in the paper's layout, the
out-of-distribution table and the DAgger ablation when the preset flew them, and the validation
tables. ``causalnav report RESULTS
--markdown docs/results/NAME.md`` writes it (:func:`write_results_page`); the docs include that
file, so no success rate on a results page is typed by hand.
"""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

from causalnav.errors import ConfigError, DataError
from causalnav.files import write_atomic
from causalnav.report import sections
from causalnav.report.document import body, demote, table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

def _code_versions(results: Path) -> list[str]:
    """The code versions recorded by the evaluations and runs of ``results`` (sorted, unique)."""
    found: set[str] = set()
    for path in [*(results / "evals").rglob("settings.json"), *(results / "runs").rglob("config.json")]:
        try:
            value = json.loads(path.read_text()).get("code_version")
        except (json.JSONDecodeError, OSError, AttributeError):
            continue
        if isinstance(value, str):
            found.add(value)
    return sorted(found)


def results_page(results: Path, command: str | None = None) -> str:
    """The Markdown of the results page of ``results`` (a folder written by ``causalnav
    reproduce``); ``command``: the command line that writes it, quoted at the top."""
    import causalnav

    results = Path(results)
    preset_file = results / "preset.toml"
    if not preset_file.is_file():
        raise DataError(f"{results} holds no preset.toml: give a results folder written by "
                        f"causalnav reproduce --out {results}")
    preset = tomllib.loads(preset_file.read_text())
    name = str(preset.get("name", "?"))
    made_by = _code_versions(results)
    closed = sections.closed_loop_table(results)
    dagger = sections.dagger_folders(results)
    from causalnav.report.ood import ood_table

    ood = ood_table(results)  # read once: the findings and the table share it
    found = sections.findings(results, closed, dagger, ood)

    parts = [f"# Results: preset `{name}`", ""]
    provenance = (f"Written by the code from the results folder `{results}` (preset `{name}`, "
                  f"version {preset.get('version', '?')}: {preset.get('description', '')}); the "
                  f"runs and flights were made by causalnav "
                  f"{', '.join(f'`{v}`' for v in made_by) if made_by else '(no version recorded)'}, "
                  f"this page by `{causalnav.code_version()}` on {time.strftime('%Y-%m-%d %H:%M %Z')}.")
    if command:
        provenance += f" To rewrite it: `{command}`."
    parts += [f"!!! info \"Where these numbers come from\"\n    {provenance}", ""]

    parts += ["## Closed-loop success per cell flown", ""]
    if closed is None:
        parts += ["No closed-loop evaluation was found under `evals/`.", ""]
    else:
        parts += [demote(body(closed.markdown()), 1, context="cells flown"), ""]

    if found:
        parts += ["## The paper's claims", "",
                  "Each verdict and its one-line reason are written by the code from the tables "
                  "(`causalnav.report.findings`); the evidence for each is in the folder's report "
                  "(`report/report.html`).", "", sections.verdict_table(found), ""]

    if closed is not None:
        parts += ["## Closed loop in the layout of the paper's Table 4", "",
                  demote(body(closed.paper_markdown()), 1, context="paper layout"), ""]

    if ood is not None:
        parts += ["## Out of distribution", "", demote(body(ood.markdown()), 1, context="out of distribution"), ""]

    validation = sorted((results / "tables").glob("yaw-*/validation.md"))
    if validation:
        parts += ["## Offline: validation and test losses", ""]
        for md in validation:
            rule = md.parent.name.removeprefix("yaw-")
            parts += [f"### Data recorded with `--yaw {rule}`", "",
                      demote(md.read_text(), 3, context=f"`--yaw {rule}` data"), ""]

    if dagger:
        from causalnav.dagger.table import markdown as dagger_markdown

        parts += ["## Learning to recover (DAgger)", "",
                  "Success per round, beside the baselines flown on the same evaluation seeds "
                  "(round 0: the run it started from).", ""]
        for folder, rows in dagger:
            parts += [f"### {folder}", "", dagger_markdown(rows), ""]

    timings_file = results / "timings.json"
    if timings_file.is_file():
        timings = json.loads(timings_file.read_text())
        seconds = timings.get("total_seconds", {})
        rows = [[k, f"{v:.0f} s"] for k, v in seconds.items()]  # in the order the stages ran
        rows.append(["all", f"{sum(seconds.values()):.0f} s"])
        finished = [r.get("finished", "?") for r in timings.get("runs", [])]
        parts += ["## Time per stage", "",
                  f"All runs into the folder ({len(finished)}, the last finished {finished[-1] if finished else '?'}).",
                  "", table(["stage", "seconds"], rows), ""]
    return re.sub(r"\n{3,}", "\n\n", "\n".join(parts)).rstrip() + "\n"


def write_results_page(results: Path, path: Path, command: str | None = None) -> Path:
    """Write :func:`results_page` of ``results`` to ``path`` (its folder is made); return it."""
    path = Path(path)
    if path.suffix != ".md":
        raise ConfigError(f"--markdown {path}: give a Markdown file name, e.g. docs/results/smoke.md")
    text = results_page(results, command=command)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, text)
