"""The report document (``report.document``): Markdown parts, figures, the self-contained HTML,
and the module graph of the report stage (no module imports one that imports it back)."""

from __future__ import annotations

import ast
import base64
from pathlib import Path

import numpy as np

from causalnav.report.document import FIGURES, Report, body, demote, headings, table

REPORT_SRC = Path(__file__).resolve().parents[2] / "src" / "causalnav" / "report"


def test_demote_moves_every_heading_down_and_leaves_the_text() -> None:
    text = "# Title\n\nsome # not a heading\n## Part\n"
    assert demote(text) == "## Title\n\nsome # not a heading\n### Part\n"
    assert demote(text, 2).splitlines()[0] == "### Title"


def test_a_stage_text_inside_a_section_says_what_it_is_about() -> None:
    text = "# Attention on the target\n\nscores\n## Table 1\n```\n# not a heading\n```\n"
    assert body(text).startswith("\nscores") and headings(text) == ["Attention on the target", "Table 1"]
    twice = demote(text, 2, context="data a") + demote(text, 2, context="data b")
    assert headings(twice) == ["Attention on the target — data a", "Table 1 — data a",
                               "Attention on the target — data b", "Table 1 — data b"]
    assert twice.splitlines()[0] == "### Attention on the target — data a"


def test_table_is_a_markdown_table() -> None:
    assert table(["a", "b"], [["1", 2]]) == "| a | b |\n|---|---|\n| 1 | 2 |"


def test_html_embeds_every_figure_so_the_one_file_travels(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    png = tmp_path / "curve.png"
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot(np.arange(3))
    fig.savefig(png)
    plt.close(fig)
    report = Report(tmp_path / "report")
    report.add("# Title")
    report.figure(png, "a curve", css_class="glance")
    assert (tmp_path / "report" / FIGURES / "curve.png").read_bytes() == png.read_bytes()
    assert f"![a curve]({FIGURES}/curve.png)" in report.markdown()
    page = report.html("t")
    assert base64.b64encode(png.read_bytes()).decode() + '" class="glance"' in page
    assert "glance" not in report.markdown()  # the class lives in the HTML only
    assert "<h1>Title</h1>" in page and "<title>t</title>" in page


def _report_imports(module: str) -> set[str]:
    tree = ast.parse((REPORT_SRC / f"{module}.py").read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return {n.split(".")[2] for n in names if n.startswith("causalnav.report.")} - {module}


def test_no_report_module_imports_one_that_imports_it_back() -> None:
    modules = [p.stem for p in REPORT_SRC.glob("*.py") if p.stem != "__init__"]
    graph = {m: _report_imports(m) & set(modules) for m in modules}
    assert graph["sections"] >= {"document"} and "build" not in graph["sections"]
    assert graph["build"] >= {"document", "sections"}

    def reaches(start: str, goal: str, seen: frozenset[str] = frozenset()) -> bool:
        return any(n == goal or (n not in seen and reaches(n, goal, seen | {n})) for n in graph[start])

    assert [m for m in modules if reaches(m, m)] == []
