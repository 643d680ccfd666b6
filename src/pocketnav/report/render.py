"""The one renderer of pocketnav's reports (the experiment report of ``demo`` / ``evaluate`` and the
validation report of ``validate``): a report is a list of blocks, written as Markdown (figures as
links) and as one self-contained HTML page (figures embedded as base64 PNG).

Blocks (tuples):

- ``("h", level, text)``: a heading;
- ``("p", text)``: a paragraph;
- ``("table", header, rows)``: a table of strings (the first column left-aligned, the others right);
- ``("img", relpath, alt)``: a PNG figure, a path relative to the report's folder;
- ``("list", items)``: a bullet list;
- ``("code", text)``: a preformatted block (JSON of the configuration).
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

Block = tuple[Any, ...]

CSS = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
       "table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #bbb;"
       "padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:left}"
       "img{max-width:100%}figcaption{font-size:90%;color:#555}pre{background:#f4f4f4;padding:1em}")


def _md_cell(c: Any) -> str:
    return str(c).replace("|", "\\|").replace("\n", " ")


def markdown(blocks: Sequence[Block]) -> str:
    """The blocks as Markdown."""
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * int(b[1]) + " " + str(b[2]))
        elif kind == "p":
            out.append(str(b[1]))
        elif kind == "table":
            head, rows = b[1], b[2]
            lines = ["| " + " | ".join(_md_cell(h) for h in head) + " |",
                     "|" + "|".join(["---"] * len(head)) + "|"]
            lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
            out.append("\n".join(lines))
        elif kind == "img":
            out.append(f"![{b[2]}]({b[1]})")
        elif kind == "list":
            out.append("\n".join(f"- {x}" for x in b[1]) if b[1] else "none")
        elif kind == "code":
            out.append("```json\n" + str(b[1]) + "\n```")
        else:
            raise ValueError(f"unknown report block {kind!r}")
    return "\n\n".join(out) + "\n"


def html_table(header: Sequence[Any], rows: Sequence[Sequence[Any]]) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def html_page(blocks: Sequence[Block], title: str, root: str | Path) -> str:
    """The blocks as one self-contained HTML page; figures are read from ``root / relpath``."""
    root = Path(root)
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{int(b[1])}>{html.escape(str(b[2]))}</h{int(b[1])}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(str(b[1]))}</p>")
        elif kind == "table":
            out.append(html_table(b[1], b[2]))
        elif kind == "img":
            data = base64.b64encode((root / b[1]).read_bytes()).decode("ascii")
            alt = html.escape(str(b[2]))
            out.append(f'<figure><img alt="{alt}" src="data:image/png;base64,{data}"/>'
                       f"<figcaption>{alt}</figcaption></figure>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{html.escape(str(x))}</li>" for x in b[1]) + "</ul>"
                       if b[1] else "<p>none</p>")
        elif kind == "code":
            out.append(f"<pre>{html.escape(str(b[1]))}</pre>")
        else:
            raise ValueError(f"unknown report block {kind!r}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body>\n" + "\n\n".join(out) + "\n</body></html>\n")
