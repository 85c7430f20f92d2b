"""The comparison page: ``compare --html FILE`` writes one self-contained HTML page that holds the measures'
table (``compare.format_table``'s text as a table), the warnings and refusals, and every figure of
``plots.render_figures`` as an embedded PNG, for a browser; written as an atomic output."""

from __future__ import annotations

import base64
import html
import re

from .fileio import atomic_output

_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1100px;color:#222;padding:0 1em}
h1{font-size:1.4em}h2{font-size:1.1em;margin-top:1.6em}
table{border-collapse:collapse;font-size:0.9em}th,td{padding:2px 10px;border-bottom:1px solid #ddd;text-align:left}
nav a{margin-right:0.8em}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums}tbody tr:nth-child(even){background:#f6f6f6}
figure{margin:1.2em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:0.9em;color:#555}.note{color:#a33}"""


def table_html(table_text: str) -> str:
    """An HTML table of ``compare.format_table``'s text (columns are two or more spaces apart)."""
    lines = [ln for ln in table_text.splitlines() if ln.strip()]
    if not lines:
        return "<table></table>"
    rows = [re.split(r"\s{2,}", ln.strip()) for ln in lines if not set(ln.strip()) <= {"-", " "}]
    head, body = rows[0], rows[1:]
    out = ["<table id='measures'>", "<thead><tr>"]
    out += [f"<th{' class=num' if c else ''}>{html.escape(h)}</th>" for c, h in enumerate(head)]
    out.append("</tr></thead><tbody>")
    for r in body:
        out.append("<tr>" + "".join(f"<td{' class=num' if c else ''}>{html.escape(x)}</td>"
                                    for c, x in enumerate(r)) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def comparison_html(title: str, table_text: str, figures, notes=()) -> str:
    """One self-contained page: the title, links to the figures, the table, any notes (warnings, refusals)
    and every figure as an embedded PNG (data URI), for a browser."""
    parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
             f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             "<nav>Figures: " + " ".join(f"<a href='#{html.escape(stem)}'>{html.escape(stem)}</a>"
                                         for stem, _, _ in figures) + "</nav>",
             "<h2>Measures</h2>", table_html(table_text)]
    parts += [f"<p class='note'>{html.escape(n)}</p>" for n in notes]
    parts.append("<h2>Figures</h2>")
    for stem, caption, images in figures:
        data = base64.b64encode(images["png"]).decode("ascii")
        parts.append(f"<figure id='{html.escape(stem)}'><img alt='{html.escape(caption)}' "
                     f"src='data:image/png;base64,{data}'><figcaption>{html.escape(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_html(path: str, title: str, table_text: str, figures, notes=()) -> None:
    """Write ``comparison_html`` to ``path`` as an atomic output."""
    with atomic_output(path, "w") as f:
        f.write(comparison_html(title, table_text, figures, notes))
