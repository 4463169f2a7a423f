"""The page toolkit: what the report's page and the sensitivity page are both built from.

A page is a list of HTML pieces, one per line of ``index.html``: :func:`head` opens it (charset,
viewport, title, style sheet, scripts), :func:`figure` shows a figure's PNG linked to its SVG,
:func:`note` is a paragraph of explanation, :func:`scroll` a box for a wide table,
:func:`files_list` closes the page with links to
the folder's files, and :func:`write_page` writes it whole. The two pages' style sheets are
put together here from the rules they share (:data:`REPORT_CSS`, :data:`SENSITIVITY_CSS`).
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from pathlib import Path

from ..run.outputs import write_text_atomic

INDEX = "index.html"
VIEWPORT = "<meta name='viewport' content='width=device-width, initial-scale=1'>"

# The rules both style sheets share.
HEADINGS = "h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }"
CAPTION = "figcaption { font-size: 0.9em; color: #555; }"
TABLE_HEAD = "th { background: #f3f3f3; }"
NOTE = ".note { color: #555; font-size: 0.9em; }"


def style_sheet(*rules: str) -> str:
    """A style sheet of one rule (or a few short ones) per line."""
    return "\n" + "\n".join(rules) + "\n"


# The report: a phone-ready page (figures and tables never wider than the screen).
REPORT_CSS = style_sheet(
    "* { box-sizing: border-box; }",
    "body { font-family: sans-serif; max-width: 1300px; margin: 1em auto; padding: 0 0.8em; "
    "color: #222;\n       overflow-wrap: break-word; }",
    HEADINGS,
    "figure { display: inline-block; margin: 0.5em 0; vertical-align: top; max-width: 100%; }",
    "figure img { max-width: min(620px, 100%); width: 100%; height: auto; border: 1px solid #eee; }",
    "figure.wide img { max-width: min(1250px, 100%); }",
    CAPTION,
    "code { overflow-wrap: anywhere; }",
    ".scroll { max-width: 100%; overflow-x: auto; }",
    "table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }",
    "th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }",
    TABLE_HEAD,
    "td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }",
    "td.best { font-weight: bold; } td.second { font-style: italic; }",
    "tr.reference td { background: #eef3fb; }",
    "td[title] { text-decoration: underline dotted #999; cursor: help; }",
    f"{NOTE} .caveat {{ border-left: 3px solid #d96; padding-left: 0.5em; }}",
    ".plot-title { margin: 0; font-weight: bold; color: #2a3f5f; }",
    ".front-row { display: flex; flex-wrap: wrap; align-items: flex-start; gap: 1em; margin: 1em 0; }",
    ".front-plot { flex: 1 1 600px; min-width: 0; max-width: 100%; }",
    ".player { flex: 0 1 330px; max-width: 100%; }",
    ".player video { display: none; width: 100%; max-width: 320px; height: auto; "
    "aspect-ratio: 4 / 3;\n                background: #000; }",
    "details { margin: 0.5em 0 1.5em; }",
    "summary { cursor: pointer; color: #246; }",
    ".returns { background: #f6f6ee; padding: 0.5em 0.8em; border-left: 3px solid #bb9; }",
    "dl.provenance { display: grid; grid-template-columns: max-content 1fr; gap: 0.2em 1em;\n"
    "                background: #f7f7f7; padding: 0.6em 0.8em; font-size: 0.9em; }",
    "dl.provenance dt { font-weight: bold; } dl.provenance dd { margin: 0; min-width: 0; }",
    "@media (max-width: 600px) {",
    "  dl.provenance { grid-template-columns: 1fr; } dl.provenance dd { margin-bottom: 0.4em; }",
    "  body { padding: 0 0.4em; } table { font-size: 0.8em; }",
    "}",
)

# The sensitivity page: wide figures, tables of numbers.
SENSITIVITY_CSS = style_sheet(
    "body { font-family: sans-serif; max-width: 1250px; margin: 2em auto; padding: 0 1em; "
    "color: #222; }",
    HEADINGS,
    "figure { display: inline-block; margin: 0.5em; vertical-align: top; }",
    "figure img { max-width: 1150px; width: 100%; border: 1px solid #eee; }",
    CAPTION,
    "table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; }",
    "th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }",
    f"{TABLE_HEAD} td.name {{ text-align: left; }}",
    "td.top { font-weight: bold; }",
    NOTE,
)


def head(
    title: str,
    css: str,
    *,
    lang: str | None = None,
    viewport: bool = False,
    scripts: Sequence[str] | None = None,
) -> list[str]:
    """The lines that open a page, up to ``<body>``: charset, ``viewport`` (a device-width
    layout), the title (``title``, escaped), the style sheet and ``scripts`` (one line each,
    an empty one allowed); without ``scripts`` the style sheet's line closes the head."""
    language = f" lang='{lang}'" if lang else ""
    lines = [f"<!DOCTYPE html><html{language}><head><meta charset='utf-8'>"]
    if viewport:
        lines.append(VIEWPORT)
    lines += [f"<title>{html.escape(title)}</title>", f"<style>{css}</style>"]
    if scripts is None:
        lines[-1] += "</head><body>"
    else:
        lines += [*scripts, "</head><body>"]
    return lines


def figure(stem: str, caption: str, wide: bool = False) -> str:
    """A figure: its PNG (``stem.png``), linked to its SVG, with ``caption`` under it."""
    s, c = html.escape(stem), html.escape(caption)
    css = ' class="wide"' if wide else ""
    return (
        f'<figure{css}><a href="{s}.svg"><img src="{s}.png" alt="{c}"></a>'
        f"<figcaption>{c}</figcaption></figure>"
    )


def note(text: str, css: str = "note") -> str:
    """A paragraph of explanation; ``text`` is HTML."""
    return f"<p class='{css}'>{text}</p>"


def scroll(content: str) -> str:
    """``content`` (a wide table) in a box that scrolls sideways on its own."""
    return f"<div class='scroll'>{content}</div>"


def files_list(paths: Iterable[str]) -> list[str]:
    """The lines that close a page: a "Files" section linking each of ``paths``."""
    links = [f"<li><a href='{html.escape(p)}'>{html.escape(p)}</a></li>" for p in paths]
    return ["<h2>Files</h2><ul>", *links, "</ul></body></html>"]


def write_page(folder: Path, lines: Iterable[str]) -> Path:
    """Write ``lines`` as ``folder/index.html`` (whole, under a temporary name first)."""
    return write_text_atomic(Path(folder) / INDEX, "\n".join(lines) + "\n")
