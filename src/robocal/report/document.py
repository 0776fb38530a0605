"""A small document model rendered as a self-contained HTML page and as Markdown.

A :class:`Report` holds sections; a section holds blocks — :class:`Text`, :class:`TableBlock`
and :class:`Figure` (a PNG, embedded in the HTML as a data URI and written beside the Markdown
file). Nothing is fetched at view time: the page works offline.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from robocal.files import atomic_write_text

__all__ = ["Figure", "Report", "Section", "TableBlock", "Text", "write_report"]


@dataclass(frozen=True)
class Text:
    """A paragraph; ``kind`` ``note`` renders as a highlighted box, ``warning`` as a red one
    (a result the reader must not miss, e.g. a calibration that validates worse)."""

    text: str
    kind: str = "plain"


@dataclass(frozen=True)
class TableBlock:
    """A table of already formatted cells.

    Attributes
    ----------
    header : sequence of str
    rows : sequence of sequence of str
    caption : str
    numeric : bool
        Right-align every column but the first.
    """

    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    caption: str = ""
    numeric: bool = True


@dataclass(frozen=True)
class Figure:
    """A PNG picture with a caption; ``name`` is its file name beside the Markdown summary."""

    png: bytes
    caption: str
    name: str


Block = Text | TableBlock | Figure


@dataclass
class Section:
    """A titled list of blocks."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> Section:
        """Append ``blocks`` in order and return this section (so calls can be chained)."""
        self.blocks.extend(blocks)
        return self


@dataclass
class Report:
    """A report: title, subtitle (one line), sections."""

    title: str
    subtitle: str = ""
    sections: list[Section] = field(default_factory=list)

    def section(self, title: str) -> Section:
        """Append and return a new section."""
        s = Section(title)
        self.sections.append(s)
        return s


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;color:#1d2330;
background:#f5f6f8}
header{background:#1f3a5f;color:#fff;padding:1.2em 2em}
header h1{margin:0;font-size:1.6em}header p{margin:.3em 0 0;opacity:.85}
main{max-width:70em;margin:0 auto;padding:1em 2em 3em}
section{background:#fff;border-radius:8px;box-shadow:0 1px 3px rgba(0,0,0,.12);
padding:.6em 1.4em 1.2em;margin:1.2em 0}
h2{color:#1f3a5f;border-bottom:2px solid #e3e7ee;padding-bottom:.3em}
table{border-collapse:collapse;margin:.8em 0 1.2em;font-size:.92em}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0;color:#38465a}
th,td{border-bottom:1px solid #e3e7ee;padding:.35em .8em}
th{background:#eef1f6;text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}
tr:hover td{background:#f7f9fc}
figure{margin:1em 0;display:inline-block;vertical-align:top;max-width:100%}
figure img{max-width:100%;border:1px solid #e3e7ee;border-radius:4px}
figcaption{font-size:.88em;color:#4a5568;margin-top:.3em;max-width:46em}
p.note{background:#fff8e1;border-left:4px solid #f0b429;padding:.5em .8em}
p.warning{background:#fdecea;border-left:4px solid #c62828;padding:.5em .8em;font-weight:600}
"""


def _numeric(cell: str) -> bool:
    """Whether a cell reads as a number (right-aligned): digits, signs, arrows, dashes."""
    return bool(cell) and all(c in "0123456789.+-−→ ±%e—" for c in cell)


def _html_block(block: Block) -> str:
    if isinstance(block, Text):
        cls = f' class="{block.kind}"' if block.kind in ("note", "warning") else ""
        return f"<p{cls}>{html.escape(block.text)}</p>"
    if isinstance(block, TableBlock):
        head = "".join(f"<th>{html.escape(h)}</th>" for h in block.header)
        body = []
        for row in block.rows:
            cells = []
            for i, cell in enumerate(row):
                cls = ' class="n"' if block.numeric and i > 0 and _numeric(cell) else ""
                cells.append(f"<td{cls}>{html.escape(cell)}</td>")
            body.append("<tr>" + "".join(cells) + "</tr>")
        cap = f"<caption>{html.escape(block.caption)}</caption>" if block.caption else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    data = base64.b64encode(block.png).decode("ascii")
    return (
        f'<figure><img alt="{html.escape(block.caption)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{html.escape(block.caption)}</figcaption></figure>"
    )


def render_html(report: Report) -> str:
    """The whole report as one self-contained HTML page."""
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{html.escape(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>{html.escape(report.title)}</h1>"
        + (f"<p>{html.escape(report.subtitle)}</p>" if report.subtitle else "")
        + "</header><main>",
    ]
    for s in report.sections:
        parts.append(f"<section><h2>{html.escape(s.title)}</h2>")
        parts.extend(_html_block(b) for b in s.blocks)
        parts.append("</section>")
    parts.append("</main></body></html>")
    return "\n".join(parts)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def render_markdown(report: Report, figure_dir: str = "figures") -> str:
    """The report as Markdown; figures are referenced as ``figure_dir/NAME``.

    Parameters
    ----------
    report : Report
        The report to render.
    figure_dir : str
        Folder of the PNG files, relative to the Markdown file.

    Returns
    -------
    str
        Markdown text: title, subtitle, a ``##`` heading per section, notes as quotes, tables
        with their captions in bold, figures as image links.
    """
    lines = [f"# {report.title}", ""]
    if report.subtitle:
        lines += [report.subtitle, ""]
    for s in report.sections:
        lines += [f"## {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, Text):
                prefix = {"note": "> ", "warning": "> **Warning:** "}.get(b.kind, "")
                lines += [prefix + b.text, ""]
            elif isinstance(b, TableBlock):
                if b.caption:
                    lines += [f"**{b.caption}**", ""]
                lines.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
                align = ["---"] + [("---:" if b.numeric else "---")] * (len(b.header) - 1)
                lines.append("| " + " | ".join(align) + " |")
                lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
                lines.append("")
            else:
                lines += [f"![{b.caption}]({figure_dir}/{b.name})", ""]
    return "\n".join(lines)


def write_report(report: Report, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``report.html`` (self-contained), ``report.md`` and ``figures/*.png``.

    Every file is written atomically (a figure through a temporary file and a rename).

    Parameters
    ----------
    report : Report
        The report to write.
    out_dir : path-like
        Output folder; it and its ``figures`` folder are created when missing.

    Returns
    -------
    dict
        ``{"html": path, "markdown": path, "figures": folder}``.
    """
    out = Path(out_dir)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for s in report.sections:
        for b in s.blocks:
            if isinstance(b, Figure):
                tmp = figures / f".{b.name}.tmp"
                tmp.write_bytes(b.png)
                os.replace(tmp, figures / b.name)
    md = atomic_write_text(out / "report.md", render_markdown(report))
    page = atomic_write_text(out / "report.html", render_html(report))
    return {"html": page, "markdown": md, "figures": figures}
