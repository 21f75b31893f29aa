"""Markdown reports as standalone HTML pages, converted by markdown-it-py (CommonMark with GFM tables).

:func:`markdown_to_html` renders a report's Markdown as CommonMark (raw HTML allowed, a line break kept as
``<br>``) and adds what the reports need on top of it, by editing markdown-it's token stream before rendering:

* every heading gets an ``id`` (:func:`heading_id`), the target of the reports' ``[text](#id)`` links;
* a table cell whose whole text is a verdict, or a verdict with its count over seeds (``settled 4/5``), gets its
  colour (``colours``);
* a paragraph made only of images becomes a gallery of thumbnails (click one for the full size);
* the layout markers ``<!--row-->``, ``<!--next-->``, ``<!--/row-->`` (HTML comments, so invisible in
  Markdown viewers) lay the blocks between them out side by side.
"""

from __future__ import annotations

import html
import re
from collections.abc import Mapping

from markdown_it import MarkdownIt
from markdown_it.token import Token

__all__ = ["LAYOUT_MARKERS", "REPORT_STYLE", "heading_id", "markdown_to_html"]

#: Layout markers of the Markdown (HTML comments there) and the HTML they become: a row of side-by-side blocks.
LAYOUT_MARKERS: dict[str, str] = {"<!--row-->": '<div class="row"><div>', "<!--next-->": "</div><div>",
                                  "<!--/row-->": "</div></div>"}  # fmt: skip

#: The page's style sheet.
REPORT_STYLE = ("body{font-family:sans-serif;max-width:1400px;margin:auto;padding:0 12px}"
                "table{border-collapse:collapse;font-size:12px;margin:6px 0}"
                "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;white-space:nowrap}th{background:#eee}"
                "td.v{text-align:center}"
                ".gallery img{width:440px;margin:2px;border:1px solid #ddd}"
                ".row{display:flex;flex-wrap:wrap;gap:28px;align-items:flex-start}.row h3{margin-top:0}"
                "h2{border-bottom:2px solid #888;margin-top:28px}a{color:#1a5fb4}")  # fmt: skip


def heading_id(text: str) -> str:
    """The HTML id of a heading (and of the links to it): lower case, runs of other characters than ``a-z``,
    ``0-9`` and ``.`` as one ``-``, stripped of leading and trailing ``-``."""
    return re.sub(r"[^a-z0-9.]+", "-", text.lower()).strip("-")


def _parser() -> MarkdownIt:
    return MarkdownIt("commonmark", {"html": True, "breaks": True}).enable("table")


def _gallery(inline: Token) -> str | None:
    """The gallery HTML of a paragraph made only of images (and line breaks); None for any other paragraph."""
    kids = inline.children or []
    images = [k for k in kids if k.type == "image"]
    if not images or any(k.type not in ("image", "softbreak", "hardbreak") for k in kids):
        return None
    out = []
    for im in images:
        src = html.escape(str(im.attrs.get("src", "")))
        alt = html.escape(im.content)
        out.append(f'<a href="{src}"><img alt="{alt}" title="{alt}" src="{src}"></a>')
    return '<div class="gallery">' + "".join(out) + "</div>\n"


#: The count of a majority verdict over seeds, after the verdict (``settled 4/5``).
_COUNT = re.compile(r"\s+\d+/\d+$")


def _transform(tokens: list[Token], colours: Mapping[str, str]) -> list[Token]:
    out: list[Token] = []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        nxt = tokens[i + 1] if i + 1 < len(tokens) else None
        if tok.type == "html_block" and tok.content.strip() in LAYOUT_MARKERS:
            tok.content = LAYOUT_MARKERS[tok.content.strip()] + "\n"
        elif tok.type == "heading_open" and nxt is not None:
            tok.attrSet("id", heading_id(nxt.content))
        elif tok.type in ("td_open", "th_open") and nxt is not None and nxt.type == "inline":
            colour = colours.get(_COUNT.sub("", nxt.content.strip()))
            if colour:
                tok.attrSet("class", "v")
                tok.attrSet("style", f"background:{colour}")
        elif tok.type == "paragraph_open" and nxt is not None and nxt.type == "inline" and not tok.hidden:
            gallery = _gallery(nxt)
            if gallery is not None:
                block = Token("html_block", "", 0)
                block.content = gallery
                out.append(block)
                i += 3  # paragraph_open, inline, paragraph_close
                continue
        out.append(tok)
        i += 1
    return out


def markdown_to_html(text: str, title: str, colours: Mapping[str, str] | None = None) -> str:
    """A standalone HTML page of a Markdown report.

    Parameters
    ----------
    text : str
        The report's Markdown (CommonMark with GFM tables, and the :data:`LAYOUT_MARKERS`).
    title : str
        The page's title.
    colours : mapping of str to str, optional
        Background colour (CSS) of a table cell by its whole text, e.g. the verdicts'.

    Returns
    -------
    str
        The HTML document.
    """
    md = _parser()
    env: dict[str, object] = {}
    tokens = _transform(md.parse(text, env), colours or {})
    body = md.renderer.render(tokens, md.options, env)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{REPORT_STYLE}</style></head><body>{body}</body></html>")  # fmt: skip
