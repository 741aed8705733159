"""The report's blocks (headings, paragraphs, code, tables, figures, collapsed appendices) and their
two renderings, Markdown and one self-contained HTML page, so the two always say the same.

Every string that comes from the user (room, mount and occluder names, currency, units) is
escaped: in the HTML with `html.escape`, in the Markdown by `_md_text` (HTML-special characters as
entities, Markdown punctuation with a backslash, code in a fence longer than any backtick run it
holds), so a viewer that renders raw HTML or links still shows the strings as text.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass

__all__ = [
    "Block",
    "Code",
    "Details",
    "Figure",
    "Heading",
    "Para",
    "Table",
    "render_html",
    "render_markdown",
]


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2
    anchor: str = ""  # the HTML id (sections a reader or a test looks for)


@dataclass(frozen=True)
class Para:
    text: str
    css: str = ""


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    name: str
    caption: str


@dataclass(frozen=True)
class Details:
    """A section collapsed in HTML (`<details>`), a plain section in Markdown."""

    title: str
    items: tuple[Block, ...]
    anchor: str = ""


Block = Heading | Para | Code | Table | Figure | Details


# ---------------------------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------------------------


_MD_PUNCT = re.compile(r"([\\`*\[\]#~])|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


def _md_text(s: str) -> str:
    """Text as Markdown that renders to exactly this text: no raw HTML, link, image or emphasis
    (underscores inside words, as in RMSE_tr, are left alone: they emphasise nothing)."""
    s = _MD_PUNCT.sub(lambda m: "\\" + m.group(0), s)
    return re.sub(r"[&<>]", lambda m: _MD_ENTITIES[m.group(0)], s)


def _md_cell(s: str) -> str:
    return _md_text(s).replace("|", "\\|").replace("\n", " ")


def _md_fence(text: str) -> str:
    """A backtick fence longer than any run of backticks in the text (CommonMark 4.5)."""
    longest = max((len(r) for r in re.findall(r"`+", text)), default=0)
    return "`" * max(3, longest + 1)


def _md_lines(b: Block, figure_files: dict[str, str] | None) -> list[str]:
    if isinstance(b, Heading):
        return ["#" * b.level + " " + _md_text(b.text).replace("\n", " "), ""]
    if isinstance(b, Para):
        text = _md_text(b.text)
        return [("**" + text.strip() + "**") if b.css else text, ""]
    if isinstance(b, Code):
        fence = _md_fence(b.text)
        return [fence, b.text, fence, ""]
    if isinstance(b, Table):
        lines = ["| " + " | ".join(_md_cell(h) for h in b.header) + " |"]
        lines.append("|" + ("-" * 3 + "|") * len(b.header))
        lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b.rows]
        lines.append("")
        if b.caption:
            lines += [f"*{_md_text(b.caption).strip()}*", ""]
        return lines
    if isinstance(b, Figure):
        if figure_files and b.name in figure_files:
            cap = _md_text(b.caption).replace("\n", " ")
            return [f"![{cap}](<{figure_files[b.name]}>)", "", f"*{cap}*", ""]
        return []
    out = ["## " + _md_text(b.title).replace("\n", " "), ""]
    for item in b.items:
        out += _md_lines(item, figure_files)
    return out


def render_markdown(items: list[Block], figure_files: dict[str, str] | None = None) -> str:
    lines: list[str] = []
    for b in items:
        lines += _md_lines(b, figure_files)
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------


_CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; max-width: 60rem;
       margin: 2rem auto; padding: 0 1rem; color: #222; line-height: 1.45; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.25rem; border-bottom: 1px solid #ccc; margin-top: 2rem; }
.table { max-width: 100%; overflow-x: auto; margin: 0.5rem 0 1rem; }
table { border-collapse: collapse; font-size: 0.85rem; }
caption { caption-side: bottom; text-align: left; font-size: 0.8rem; color: #555;
          padding-top: 0.25rem; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.45rem; text-align: left; vertical-align: top;
         overflow-wrap: break-word; }
th { background: #f0f0f0; }
figure { margin: 1rem 0; } figure img { max-width: min(100%, 42rem); height: auto; }
#figure-plan img, #figure-pixel_density img { max-width: 100%; }
figcaption { font-size: 0.85rem; color: #555; }
pre { background: #f6f6f6; padding: 0.5rem; overflow-x: auto; white-space: pre-wrap;
      overflow-wrap: break-word; }
p { overflow-wrap: break-word; }
p.rec { font-size: 1.1rem; font-weight: bold; } p.warn { font-size: 1.1rem; font-weight: bold;
       color: #a00; }
details { margin: 1rem 0; border: 1px solid #ddd; padding: 0.3rem 0.7rem; }
details > summary { font-size: 1.1rem; font-weight: bold; cursor: pointer; }
@media print { body { margin: 0; max-width: none; } figure, table { page-break-inside: avoid; }
               h2 { page-break-after: avoid; } details > *:not(summary) { display: block; } }
"""


def _id(anchor: str) -> str:
    return f' id="{html.escape(anchor)}"' if anchor else ""


def _html(b: Block, images: dict[str, bytes]) -> str:
    e = html.escape
    if isinstance(b, Heading):
        return f"<h{b.level}{_id(b.anchor)}>{e(b.text)}</h{b.level}>"
    if isinstance(b, Para):
        cls = f' class="{e(b.css)}"' if b.css else ""
        return f"<p{cls}>{e(b.text)}</p>"
    if isinstance(b, Code):
        return f"<pre><code>{e(b.text)}</code></pre>"
    if isinstance(b, Table):
        head = "".join(f"<th>{e(h)}</th>" for h in b.header)
        body = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in b.rows)
        cap = f"<caption>{e(b.caption)}</caption>" if b.caption else ""
        return (
            f'<div class="table"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{body}</tbody></table></div>"
        )
    if isinstance(b, Figure):
        png = images.get(b.name)
        if png is None:
            return ""
        data = base64.b64encode(png).decode("ascii")
        return (
            f'<figure id="figure-{e(b.name)}"><img alt="{e(b.caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{e(b.caption)}</figcaption></figure>'
        )
    inner = "\n".join(_html(x, images) for x in b.items)
    return f"<details{_id(b.anchor)}><summary>{e(b.title)}</summary>\n{inner}\n</details>"


def render_html(items: list[Block], images: dict[str, bytes], title: str) -> str:
    """One self-contained HTML page: PNG figures embedded as base64 data URIs; text escaped."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
    ]
    parts += [h for b in items if (h := _html(b, images))]
    parts.append("</body></html>")
    return "\n".join(parts)
