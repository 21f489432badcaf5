"""The report as a document: Markdown parts, the figures they reference, and the HTML twin with
every figure embedded. :mod:`causalnav.report.build` and :mod:`causalnav.report.sections` both
write into a :class:`Report`.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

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
img.glance{max-height:38vh;width:auto;display:block}.verdicts table{display:table}
.verdicts td{white-space:normal}.verdicts td:nth-child(2){white-space:nowrap}details{margin:.6em 0}summary{cursor:pointer}
blockquote{border-left:4px solid #c0392b;margin:1em 0;padding:.2em 1em;background:#fdf3f2}
"""


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table: one ``header`` row, then ``rows`` (cells turned into text)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def demote(markdown: str, levels: int = 1, context: str = "") -> str:
    """Headings ``levels`` levels down (a stage's own Markdown inside a report section); with a
    ``context`` (the dataset or run the text is about), every heading says it, so two stages'
    texts with the same headings stay apart."""
    suffix = f" — {context}" if context else ""
    return re.sub(r"^(#+)( .*)$", lambda m: m.group(1) + "#" * levels + m.group(2) + suffix, markdown, flags=re.M)


def body(markdown: str) -> str:
    """The text under a stage file's title: its leading ``# ...`` line left out."""
    return re.sub(r"\A\s*# [^\n]*\n", "", markdown)


def headings(markdown: str) -> list[str]:
    """Every heading's text (outside fenced code), in order."""
    text = re.sub(r"^```.*?^```", "", markdown, flags=re.M | re.S)
    return [m.group(2).strip() for m in re.finditer(r"^(#+) (.*)$", text, flags=re.M)]


class Report:
    """Accumulates Markdown and the figures it references."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.figures = root / FIGURES
        self.figures.mkdir(parents=True, exist_ok=True)
        self.parts: list[str] = []
        self.classes: dict[str, str] = {}  # figure file -> its HTML image's class

    def add(self, text: str) -> None:
        self.parts.append(text.strip() + "\n")

    def figure(self, source: Path, caption: str, name: str | None = None, css_class: str = "") -> None:
        """Copy ``source`` (a PNG) into the figures folder and reference it (``css_class``: the
        HTML image's class, e.g. ``glance``, sized to share the first screen)."""
        target = self.figures / (name or source.name)
        if source.resolve() != target.resolve():
            target.write_bytes(source.read_bytes())
        if css_class:
            self.classes[target.name] = css_class
        self.add(f"![{caption}]({FIGURES}/{target.name})\n\n*{caption}*")

    def markdown(self) -> str:
        return "\n".join(self.parts)

    def html(self, title: str) -> str:
        import markdown

        content = markdown.markdown(self.markdown(), extensions=["tables", "fenced_code", "md_in_html"])

        def embed(match: re.Match[str]) -> str:
            path = self.root / match.group(1)
            if not path.is_file():
                return match.group(0)
            data = base64.b64encode(path.read_bytes()).decode()
            css = self.classes.get(path.name)
            return f'src="data:image/png;base64,{data}"' + (f' class="{css}"' if css else "")

        content = re.sub(r'src="(figures/[^"]+\.png)"', embed, content)
        return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}"
                f"</title><style>{CSS}</style></head><body>\n{content}\n</body></html>\n")
