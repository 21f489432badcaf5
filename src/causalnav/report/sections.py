"""The report's sections, each built from one stage's folder under the results folder."""

from __future__ import annotations

import csv
import os
import sys
from pathlib import Path
from typing import Any

from causalnav.report.document import Report, body, demote
from causalnav.report.findings import (
    NO_DATA,
    USE_CLAIM,
    Finding,
    attention_findings,
    closed_loop_findings,
    recovery_findings,
    validation_findings,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def _preset(results: Path) -> dict[str, Any]:
    path = results / "preset.toml"
    return tomllib.loads(path.read_text()) if path.is_file() else {}


def _rel(path: Path, report: Report) -> str:
    return os.path.relpath(path, report.root)


def worlds(report: Report, results: Path) -> None:
    """Contact sheets: each world of the preset under every weather."""
    from causalnav.sim.preview import PreviewConfig, make_preview

    preset = _preset(results)
    report.add("## Worlds and weathers\n\nA short flight in each world (columns) under each weather "
               "(rows); the weathers are post-processes of the same rendered frames.")
    for world in preset.get("data", {}).get("worlds", ["forest"]):
        path = report.figures / f"world-{world}.png"
        if not path.is_file():
            make_preview(PreviewConfig(world=world, seed=int(preset.get("seed", 0)), image_size=96,
                                       columns=5, seconds=4.0), path)
        report.figure(path, f"{world}: frames of a short flight under every weather")


def _curves(report: Report, results: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted((results / "runs").rglob("metrics.csv"))
    if not runs:
        return
    groups: dict[str, list[Path]] = {}
    for m in runs:
        rel = m.parent.relative_to(results / "runs")
        groups.setdefault(f"{rel.parts[0]} {rel.parts[1]}", []).append(m)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.5 * len(groups), 3.6), squeeze=False)
    for ax, (name, files) in zip(axes[0], sorted(groups.items()), strict=True):
        for m in files:
            with m.open() as f:
                rows = [r for r in csv.DictReader(f) if r["val_loss"]]
            rel = m.parent.relative_to(results / "runs")
            ax.plot([int(r["epoch"]) for r in rows], [float(r["val_loss"]) for r in rows], marker="o",
                    label=f"{rel.parts[2]} {rel.parts[3]}")
        ax.set_title(name)
        ax.set_xlabel("epoch (-1: untrained)")
        ax.set_ylabel("validation loss (-cosine)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = report.figures / "training-curves.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    report.figure(path, "validation loss per epoch of every run (lower is better; -1 is perfect)")


def validation(report: Report, results: Path) -> None:
    """The validation tables (with the best constant and the test split) and the curves."""
    report.add("## Offline: validation and test losses\n\nThe paper's Tables 1-3: cosine loss of the "
               "predicted direction on held-out windows (-1 is perfect), beside the best constant "
               "direction fitted on the training split and the paper's numbers.")
    for md in sorted((results / "tables").glob("yaw-*/validation.md")):
        rule = md.parent.name.removeprefix("yaw-")
        report.add(f"### Data recorded with `--yaw {rule}`\n\n"
                   + demote(md.read_text(), 3, context=f"`--yaw {rule}` data"))
    _curves(report, results)


def closed_loop_table(results: Path) -> Any:
    """The closed-loop table of ``results/evals`` (read once per report), None without one."""
    from causalnav.errors import DataError
    from causalnav.evaluation.table import build_closed_loop_table

    try:
        return build_closed_loop_table(results / "evals")
    except DataError:
        return None


CLOSED_LOOP_FIGURE = "closed-loop.png"


def verdict_table(found: list[Finding]) -> str:
    """The claims as a Markdown table: claim, verdict, the brief one-line reason."""
    from causalnav.report.document import table as markdown_table

    rows = [[f.claim, f"**{f.verdict}**", f.reason(brief=True)] for f in found]
    return markdown_table(["claim of the paper", "our results", "why"], rows)


def glance(report: Report, found: list[Finding], closed: Any) -> None:
    """The report's first screen: every claim's verdict with a one-line reason and the chart of
    success per model per cell beside the baselines; right below it, the closed-loop table in
    the paper's Table 4 layout beside the paper's numbers (the evidence follows further down);
    ``closed``: :func:`closed_loop_table`."""
    verdicts = verdict_table(found)
    # in a div of its own so its lines wrap to the page's width (the other tables scroll)
    report.add("## At a glance\n\n" + (f'<div class="verdicts" markdown="1">\n\n{verdicts}\n\n</div>'
                                        if found else "Nothing was measured yet."))
    if closed is not None:
        path = closed.figure(report.figures / CLOSED_LOOP_FIGURE)
        report.figure(path, "closed-loop success per cell with 95% Wilson intervals, every model beside "
                      "the baselines (hatched); the table follows, every cell flown is in the closed-loop "
                      "section", css_class="glance")
        report.add("### Side by side with the paper's Table 4\n\n"
                   + demote(body(closed.paper_markdown()), 2, context="paper layout"))


def closed_loop(report: Report, results: Path, table: Any) -> None:
    """The closed-loop tables (``table``: :func:`closed_loop_table`; both protocols, with the
    baselines) in the paper's layout and per cell flown, and the videos (the chart is on the
    first screen, :func:`glance`)."""
    report.add("## Closed loop (the paper's Table 4)\n\nProtocol `paper`: the yaw faces the target "
               "from the simulator (the authors' oracle); `free`: nothing from the simulator enters "
               "the command, the heading follows the commanded direction. The chart is at the top.")
    if table is None:
        report.add("No closed-loop evaluation was found.")
        return
    report.add("The paper's layout of these flights is at the top, under At a glance.")
    report.add("### Every cell flown\n\n" + demote(body(table.markdown()), 2, context="every cell flown"))
    videos = sorted((results / "evals").rglob("videos/*.mp4"))
    if videos:
        links = [f"- [{v.parent.parent.relative_to(results / 'evals')}/{v.name}]({_rel(v, report)})" for v in videos]
        report.add("**Flights** (annotated videos: target and future path drawn)\n\n" + "\n".join(links))


def dagger_folders(results: Path) -> list[tuple[str, list[Any]]]:
    """(name, rows) of every DAgger folder under ``results/dagger`` that holds an evaluation
    (read once per report: :func:`recover` and :func:`findings` take what this returns)."""
    from causalnav.dagger import dagger_rows
    from causalnav.errors import DataError

    found = []
    for settings in sorted((results / "dagger").rglob("dagger.json")):
        try:
            rows = dagger_rows(settings.parent)
        except DataError:
            continue
        found.append((str(settings.parent.relative_to(results / "dagger")), rows))
    return found


def recover(report: Report, results: Path, folders: list[tuple[str, list[Any]]] | None = None) -> None:
    """Learning to recover: success per DAgger round per model with intervals, beside the
    baselines flown on the same evaluation seeds (``folders``: :func:`dagger_folders`, read
    here when not given)."""
    from causalnav.dagger.table import figure, markdown

    folders = dagger_folders(results) if folders is None else folders
    if not folders:
        return
    report.add("## Learning to recover (DAgger)\n\nEach round the learner flies with the expert "
               "shadowing it (the expert labels every state and flies a share beta of the 1 s "
               "periods); the learner is retrained on the expert data plus every round so far with "
               "the expert's labels, then flown on the same held-out evaluation seeds as the "
               "baselines. Round 0 is the run it started from.")
    for name, rows in folders:
        report.add(f"### {name}\n\n" + markdown(rows))
        path = figure(rows, report.figures / f"dagger-{name.replace('/', '-')}.png")
        report.figure(path, f"{name}: success per round with 95% Wilson intervals; dashed: the baselines")


def analysis(report: Report, results: Path) -> None:
    """Saliency figures and videos, attention tables and histograms, causal heat maps."""
    root = results / "analysis"
    report.add("## What the networks look at\n\nVisualBackProp saliency of the shared conv head "
               "(bright: what drives the output), laid out like the paper's Figure 1.")
    for fig in sorted(root.glob("explain/**/*-figure.png")):
        report.figure(fig, f"saliency, {fig.parent.name}: rows are models, columns frames of one flight",
                      name=f"saliency-{fig.parent.name}-{fig.name}")
    videos = sorted(root.glob("explain/**/*.mp4"))
    if videos:
        report.add("Saliency videos: " + ", ".join(f"[{v.parent.name}/{v.name}]({_rel(v, report)})" for v in videos))
    report.add("### Attention on the target\n\nThe share of saliency inside the target's exact mask "
               "(dilated by 2 px) over the share of the image the mask covers: 1 = no preference "
               "(a uniform map), higher = looks at the target. Mean over frames with the target in "
               "view, 95% bootstrap interval, n frames.")
    from causalnav.analysis.attention_eval import SKIPPED_FILE

    for md in sorted([*root.glob("attention/**/attention.md"), *root.glob(f"attention/**/{SKIPPED_FILE}")]):
        report.add(f"#### Data {md.parent.name}\n\n" + demote(body(md.read_text()), 4))
    for png in sorted(root.glob("attention/**/*.png")):
        report.figure(png, f"attention scores per frame, {png.parent.name}", name=f"attention-{png.parent.name}-{png.name}")
    report.add("### Causal coefficients (Proposition 1)\n\nA = dF/dx at I = 0 (how neurons drive each "
               "other), C = dF/dI at x = 0 (how the inputs drive them), B = d2F/dxdI (how inputs "
               "change the coupling), laid out on the NCP wiring's layers.")
    for png in sorted(root.glob("causal/**/*.png")):
        report.figure(png, f"causal coefficients of {png.parent.name}", name=f"causal-{png.parent.name}.png")


def _attention_rows(results: Path) -> list[dict[str, Any]]:
    rows = []
    for path in sorted((results / "analysis").glob("attention/**/attention.csv")):
        frames = _attention_frame_scores(path.parent / "attention_scores.npz")
        with path.open() as f:
            for r in csv.DictReader(f):
                if r.get("mean") in (None, "", "nan"):
                    continue
                label = r["model"]
                if r.get("reference") in ("True", "true", "1"):
                    if not label.endswith(" untrained"):
                        continue  # the uniform map and the mask: constants of the score itself
                    label = label.replace(" untrained", "/untrained")
                rows.append({"family": label.replace(" ", "/").split("/")[0], "label": label,
                             "group": f"{path.parent.name}, {r['weather']}", "mean": r["mean"], "low": r["ci_lo"],
                             "high": r["ci_hi"], "n": r["frames"]})
                if (label, r["weather"]) in frames:  # per-frame scores: compared frame by frame
                    rows[-1]["scores"] = frames[(label, r["weather"])]
    return rows


def _attention_frame_scores(path: Path) -> dict[tuple[str, str], list[float]]:
    """``{(run label, weather): scores}`` of ``attention_scores.npz`` (the frames in one order for
    every run of the folder), or ``{}`` where the file is missing (older analysis folders)."""
    if not path.is_file():
        return {}
    import numpy as np

    with np.load(path, allow_pickle=False) as npz:
        labels, weathers, scores = [str(x) for x in npz["labels"]], [str(x) for x in npz["weathers"]], npz["scores"]
    return {(label, weather): scores[i, j].astype(float).tolist()
            for i, label in enumerate(labels) for j, weather in enumerate(weathers)}


def _validation_rows(results: Path) -> list[dict[str, Any]]:
    rows = []
    for path in sorted((results / "tables").glob("yaw-*/validation.csv")):
        with path.open() as f:
            for r in csv.DictReader(f):
                split = r.get("verdict_split") or "val"
                loss = r.get("test_mean") if split == "test" else r.get("mean")
                reference = r.get(f"{(r.get('reference') or 'constant').split()[0]}_{split}")
                delta = r.get(f"delta_{split}_mean")
                if r.get("model") and "" not in (loss or "", reference or "", delta or ""):
                    rows.append({"model": r["model"], "loss": loss, "reference": reference, "delta": delta,
                                 "spread": r.get(f"delta_{split}_std") or 0.0, "split": split,
                                 "beats": r.get("beats_constant", ""), "seeds": r.get("n_seeds", "?"),
                                 "where": f"{path.parent.name}/{r.get('task', '')}-{r.get('world', '')}"})
    return rows


#: ``findings(..., ood=READ)``: read the OOD table here (None means nothing flew out of distribution).
READ: Any = object()


def findings(results: Path, table: Any, dagger: list[tuple[str, list[Any]]] | None = None,
             ood: Any = READ) -> list[Finding]:
    """Every claim's verdict, from the tables on disk (``table``: :func:`closed_loop_table`;
    ``dagger``: :func:`dagger_folders`, read here when not given; ``ood``:
    :func:`causalnav.report.ood.ood_table`, read here when not given)."""
    out: list[Finding] = []
    validation_rows = _validation_rows(results)
    if validation_rows:
        out.append(validation_findings(validation_rows))
    if table is not None:
        out += closed_loop_findings(table)
    dagger = dagger_folders(results) if dagger is None else dagger
    if dagger:
        use = next((f for f in out if f.claim == USE_CLAIM), None)
        if use is None:
            use = Finding(USE_CLAIM, NO_DATA, unit="model x cell pairs")
            out.append(use)
        recovery_findings(use, dagger)
    attention = _attention_rows(results)
    if attention:
        out.append(attention_findings(attention))
    from causalnav.report.ood import ood_finding, ood_table

    ood = ood_table(results) if ood is READ else ood
    if ood is not None:  # the follow-up paper's claim, where static cells flew out of distribution
        out.append(ood_finding(ood))
    return out
