"""The HTML report's front page: reports/report.md rendered to an HTML fragment.

`snakemake --report` shows the workflow description (workflow/report/workflow.rst) as its front
page; that page includes the fragment written here, so the claims table with its verdicts, the
side-by-side tables and the provenance are read in the browser, not downloaded as Markdown.
Links to files that are results of the report (figures, stats.md, recordings) open them in the
report's own viewer; verdicts and the open/closed-loop columns take the palette's colours.

The Markdown is the subset g2p.report.build writes: `#` headings, paragraphs, `- ` lists, pipe
tables, and inline `code`, **bold**, *italic*, [links](target) and <br>.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from g2p import palette as P
from g2p import paths
from g2p.artifacts.parquet import write_text
from g2p.report.checks import HOLDS, NOT_EVALUATED, NOT_HOLD, PARTLY

# The fragment the front page (workflow/report/workflow.rst) includes; Markdown links are
# relative to the report's directory.
FRONT_PAGE = paths.REPORT_FRONT_PAGE
MD_DIR = os.path.dirname(paths.REPORT_MD)
_INLINE = re.compile(r"`([^`]+)`|\*\*(.+?)\*\*|\*(.+?)\*|\[([^\]]+)\]\(([^)\s]+)\)|<br>")
_TABLE_SEP = re.compile(r"^\|(\s*:?-{3,}:?\s*\|)+\s*$")
# Verdict -> palette key of its colour: holds like the closed loop's success, not like its
# failure; 'partly' and 'not evaluated' in the published grey.
VERDICT_COLORS = {HOLDS: "ol_with_cl_map", PARTLY: "published", NOT_HOLD: "cl_with_ol_map",
                  NOT_EVALUATED: "published"}
LOOP_HEADERS = {"OL": "open", "CL": "closed"}


def result_link(target: str, md_dir: str) -> str:
    """The href of a Markdown link: a file of the run (relative to the Markdown's directory)
    opens in the Snakemake report's viewer; absolute URLs and anchors are kept."""
    if re.match(r"^[a-z]+:|^#", target):
        return target
    path = os.path.normpath(os.path.join(md_dir, target)).replace(os.sep, "/")
    return f"javascript:app.showResultInfo('{path}')"


def inline(text: str, md_dir: str) -> str:
    """One line of Markdown inline markup as HTML (everything else escaped)."""
    out, pos = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[pos:m.start()], quote=False))
        code, bold, ital, label, target = m.groups()
        if code is not None:
            out.append(f"<code>{html.escape(code, quote=False)}</code>")
        elif bold is not None:
            out.append(f"<strong>{inline(bold, md_dir)}</strong>")
        elif ital is not None:
            out.append(f"<em>{inline(ital, md_dir)}</em>")
        elif label is not None:
            href = html.escape(result_link(target, md_dir), quote=False).replace('"', "&quot;")
            out.append(f'<a href="{href}">{inline(label, md_dir)}</a>')
        else:
            out.append("<br>")
        pos = m.end()
    out.append(html.escape(text[pos:], quote=False))
    return "".join(out)


def _cells(line: str) -> list[str]:
    """Cells of a pipe-table row; `\\|` is a literal bar inside a cell."""
    body = line.strip()[1:-1] if line.strip().endswith("|") else line.strip()[1:]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]


def _style(color: str) -> str:
    return f' style="color:{color};font-weight:bold"'


def _header_cell(cell: str, md_dir: str, palette: Mapping[str, Any]) -> str:
    loop = next((LOOP_HEADERS[w] for w in cell.split() if w in LOOP_HEADERS), None)
    style = _style(P.hex_color(palette, loop)) if loop else ""
    return f"<th{style}>{inline(cell, md_dir)}</th>"


def _body_cell(cell: str, md_dir: str, palette: Mapping[str, Any]) -> str:
    plain = cell.strip("*")
    style = _style(P.hex_color(palette, VERDICT_COLORS[plain])) if plain in VERDICT_COLORS else ""
    return f"<td{style}>{inline(cell, md_dir)}</td>"


def _table(rows: list[str], md_dir: str, palette: Mapping[str, Any]) -> list[str]:
    head = "".join(_header_cell(c, md_dir, palette) for c in _cells(rows[0]))
    body = ["<tr>" + "".join(_body_cell(c, md_dir, palette) for c in _cells(r)) + "</tr>" for r in rows[2:]]
    return ['<table class="g2p">', f"<thead><tr>{head}</tr></thead>", "<tbody>", *body, "</tbody>", "</table>"]


# Snakemake's report shows the description in a narrow `prose max-w-lg` column beside the rule
# graph, centred vertically (so a tall page loses its top): start it at the top and widen the
# column so the tables are legible (the graph stays to its right), never at the expense of the
# menu or a result's panel (nav).
STYLE = """<style>
.overflow-auto.items-center:has(.g2p-report) { align-items: flex-start; justify-content: flex-start; }
.prose:has(.g2p-report) { max-width: none; }
.g2p-report { max-width: 1100px; }
nav.h-screen { flex-shrink: 0; }
.g2p-report table.g2p { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.85em; }
.g2p-report table.g2p th, .g2p-report table.g2p td { border: 1px solid #888; padding: 3px 6px; vertical-align: top;
  text-align: left; }
.g2p-report table.g2p thead { background: rgba(127, 127, 127, 0.15); }
.g2p-report a { text-decoration: underline; }
.g2p-report code { font-size: 0.95em; }
.g2p-report code::before, .g2p-report code::after { content: none; }
.g2p-report td[style] strong { color: inherit; }
</style>"""


def markdown_to_html(text: str, palette: Mapping[str, Any], md_dir: str = MD_DIR) -> str:
    """The report's Markdown as one HTML fragment (a <div class="g2p-report">)."""
    out, para, lines = [STYLE, '<div class="g2p-report">'], [], text.splitlines()

    def flush() -> None:
        if para:
            out.append(f"<p>{inline(' '.join(para), md_dir)}</p>")
            para.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if line.startswith("|") and i + 1 < len(lines) and _TABLE_SEP.match(lines[i + 1].strip()):
            flush()
            j = i + 2
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out += _table(lines[i:j], md_dir, palette)
            i = j
            continue
        if m := re.match(r"^(#{1,6}) (.*)$", line):
            flush()
            n = len(m.group(1))
            out.append(f"<h{n}>{inline(m.group(2), md_dir)}</h{n}>")
        elif line.startswith("- "):
            flush()
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{inline(lines[i][2:].strip(), md_dir)}</li>")
                i += 1
            out += ["<ul>", *items, "</ul>"]
            continue
        elif not line.strip():
            flush()
        else:
            para.append(line.strip())
        i += 1
    flush()
    out.append("</div>")
    return "\n".join(out) + "\n"


def write_front_page(report_md: str | Path, out: str | Path, palette: Mapping[str, Any],
                     md_dir: str = MD_DIR) -> Path:
    """Render `report_md` (a path under `md_dir` in the run directory) to the HTML fragment `out`."""
    text = Path(report_md).read_text(encoding="utf-8")
    return write_text(markdown_to_html(text, palette, md_dir), Path(out))
