"""The HTML report's front page: reports/report.md (as g2p.report.build writes it) rendered to HTML."""

from __future__ import annotations

import re
from pathlib import Path

from g2p.report.build import ClaimResult, claims_table
from g2p.report.checks import HOLDS, NOT_HOLD, PARTLY
from g2p.report.html import markdown_to_html, write_front_page


def report_md(tmp_path: Path) -> str:
    """A report.md with the real claims table (g2p.report.build) of three claims."""
    (tmp_path / "figures").mkdir()
    for f in ("across_tasks.png", "across_tasks.pdf"):
        (tmp_path / "figures" / f).write_bytes(b"x")
    results = [ClaimResult("closed_beats_open", "Closed loop beats open loop", "reduces the error", "0.373 | 0.099",
                           HOLDS, None, "n/a", [("across_tasks", tmp_path / "figures" / "across_tasks.png")]),
               ClaimResult("plateau", "Plateau", "plateaus", "~6", PARTLY, None, "few refinements", []),
               ClaimResult("delay", "Delay", "tolerates", "100 ms", NOT_HOLD, None, "too slow", [])]
    lines = ["# Reproduction report", "", "## Claims", "", "Verdicts: **1** hold.", ""]
    lines += claims_table(results, tmp_path)
    lines += ["", "## Side by side", "", "| task | this run OL | this run CL |", "| --- | --- | --- |",
              "| cyclical | 0.5 ± 0.1 | 0.08 ± 0.01 |", "", "## Provenance", "",
              "- Config hash: `abc123`; see [stats.md](stats.md).", "- Physics steps: 907,380."]
    return "\n".join(lines) + "\n"


def test_front_page_renders_the_verdict_table_with_links_and_palette(tmp_path, quick_cfg):
    pal = quick_cfg["palette"]
    page = markdown_to_html(report_md(tmp_path), pal, md_dir="reports")
    tables = re.findall(r"<table.*?</table>", page, flags=re.S)
    assert len(tables) == 2
    claims = tables[0]
    heads = re.findall(r"<th(?: [^>]*)?>(.*?)</th>", claims)
    assert heads == ["#", "claim", "the paper", "published", "this simulation [CI]", "verdict", "evidence (checks)",
                     "figure"]
    rows = re.findall(r"<tr>(.*?)</tr>", claims.split("<tbody>")[1], flags=re.S)
    cells = [re.findall(r"<td[^>]*>(.*?)</td>", r) for r in rows]
    assert [c[5] for c in cells] == ["<strong>holds</strong>", "<strong>partly</strong>", "<strong>does not hold</strong>"]
    assert f'<td style="color:{pal["ol_with_cl_map"]};font-weight:bold"><strong>holds</strong>' in claims
    assert f'<td style="color:{pal["cl_with_ol_map"]};font-weight:bold"><strong>does not hold</strong>' in claims
    # An escaped bar stays inside its cell; the claim's figure opens in the report's viewer.
    assert cells[0][3] == "0.373 | 0.099"
    assert "<a href=\"javascript:app.showResultInfo('reports/figures/across_tasks.png')\">across_tasks</a>" in cells[0][7]
    # Side-by-side table: the OL/CL columns in the loop colours; provenance as a list with code and links.
    assert f'<th style="color:{pal["open"]};font-weight:bold">this run OL</th>' in tables[1]
    assert f'<th style="color:{pal["closed"]};font-weight:bold">this run CL</th>' in tables[1]
    assert "<li>Config hash: <code>abc123</code>; see <a href=\"javascript:app.showResultInfo('reports/stats.md')\">" \
           "stats.md</a>.</li>" in page
    assert "<h2>Provenance</h2>" in page and "<script" not in page


def test_front_page_escapes_html_and_is_written_atomically(tmp_path, quick_cfg):
    md = tmp_path / "report.md"
    md.write_text("A <b>tag</b> & `x < 1` and *it*\n")
    out = write_front_page(md, tmp_path / "front.html", quick_cfg["palette"])
    page = out.read_text()
    assert "<p>A &lt;b&gt;tag&lt;/b&gt; &amp; <code>x &lt; 1</code> and <em>it</em></p>" in page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["front.html", "report.md"]
