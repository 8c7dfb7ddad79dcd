"""A self-contained HTML report: an abstract, a table of contents, sections of text, tables and
numbered figures (inline SVG, or PNG/GIF as base64), readable offline with no script.

A :class:`Report` collects blocks in order; :meth:`Report.write` renders one HTML file that needs
nothing else (no external CSS, scripts, fonts or image files). Headings of level 2 and 3 get
anchors and enter the table of contents. A figure enlarges when clicked and closes with its
"close" link or the browser's back button: plain HTML/CSS (the ``:target`` selector), no script.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Report", "FigureRef", "Markup", "svg_for_inline", "fmt_number", "fmt_percent", "fmt_quantity"]

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 1.5em auto; max-width: 1280px;
       color: #222; line-height: 1.45; padding: 0 1.2em; }
h1 { border-bottom: 2px solid #444; padding-bottom: .2em; margin-bottom: .3em; }
h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
h3 { margin-top: 1.5em; }
.tablewrap { max-width: 100%; overflow-x: auto; margin: .6em 0 1.2em; }
table { border-collapse: collapse; font-size: 0.85em; }
table.compact { font-size: 0.8em; } table.compact td, table.compact th { padding: 2px 5px; }
th.group { text-align: center; background: #e6e6e6; border-left: 2px solid #999; }
td.gs, th.gs { border-left: 2px solid #999; }
td.tie { background: #efefef; color: #777; } td.unit { white-space: nowrap; color: #555; }
.abstract p { margin: .4em 0; } .abstract p.detail { font-size: .9em; color: #444; }
h4 { margin: 1.3em 0 .3em; } ul.breakdown { margin: .2em 0; padding-left: 1.4em; }
details { margin: .3em 0 .8em; } details summary { cursor: pointer; color: #2a4f8a; }
caption { caption-side: top; text-align: left; font-size: 0.95em; color: #444; padding-bottom: .3em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
td.num { text-align: right; font-family: Menlo, Consolas, monospace; white-space: nowrap; }
.holds { background: #d9f2d9; font-weight: bold; }
.part { background: #fbf0c8; font-weight: bold; }
.fails { background: #f6d5d5; font-weight: bold; }
.contra { background: #e9b8b8; font-weight: bold; }
.untestable { background: #e4e4e4; font-weight: bold; }
.changed { outline: 2px solid #c33; }
.abstract { background: #f4f7fb; border-left: 4px solid #4a74b5; padding: .6em 1.1em; font-size: 1.02em; }
.note { background: #f7f7f7; border-left: 4px solid #999; padding: .5em 1em; }
nav.toc { background: #fafafa; border: 1px solid #ddd; padding: .4em 1.2em; margin: 1em 0; font-size: 0.92em; }
nav.toc ol { margin: .2em 0; padding-left: 1.4em; } nav.toc li { margin: .1em 0; break-inside: avoid; }
nav.toc > ol { columns: 2; column-gap: 3em; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(600px, 1fr)); gap: 14px; margin: .8em 0; }
figure { margin: 0; background: #fff; }
figure.wide { grid-column: 1 / -1; justify-self: center; width: 100%; }
figure a.zoom { display: block; cursor: zoom-in; }
figure img, figure svg { width: 100%; height: auto; border: 1px solid #ddd; display: block; box-sizing: border-box; }
figcaption { font-size: 0.85em; color: #444; margin-top: .25em; }
figure a.close { display: none; }
figure:target { position: fixed; inset: 1.5vh 1.5vw; max-width: none !important; width: auto; box-sizing: border-box;
                z-index: 100; overflow: auto;
                padding: .8em 1em; box-shadow: 0 0 0 100vmax rgba(0, 0, 0, .55); border-radius: 4px; }
figure:target a.zoom { cursor: default; }
figure:target a.close { display: inline-block; position: sticky; top: 0; float: right; background: #333; color: #fff;
                        padding: .15em .7em; border-radius: 3px; text-decoration: none; z-index: 2; }
code { background: #f3f3f3; padding: 0 3px; }
"""


class Markup(str):
    """A table cell that is already HTML (not escaped again), e.g. ``Markup("<b>x</b><br>y")``."""


def fmt_number(x: float, digits: int = 3, *, sci: bool = False) -> str:
    """``x`` with ``digits`` significant digits: "432", "0.0185", "1700", and a power of ten below
    0.01 or from 1e4 ("4.86e-3", "1e-5", "3.9e5"; never "1e+02" or "2.3e-07"). ``sci``: always a
    power of ten, keeping the trailing zeros of the mantissa ("2.0e-5"). "n/a" when not finite."""
    x = float(x)
    if x != x:
        return "n/a"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    if not sci:
        text = f"{x:.{digits}g}"
        if "e" in text and 1 <= abs(float(text)) < 1e4:  # 99.96 to 2 digits: "100", not "1e+02"
            return f"{float(text):.0f}"
        if 10 ** digits <= abs(x) < 1e4:  # 1700, not 1.7e+03
            return f"{x:.0f}"
        if abs(x) >= 1e-2 and "e" not in text:
            return text
    mant, exp = f"{x:.{digits - 1}e}".split("e")
    if not sci and "." in mant:
        mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def fmt_percent(fraction: float, digits: int = 3) -> str:
    """A fraction as a percentage: 1.0 -> "100 %", 0.0002 -> "0.02 %", 2.2e-14 -> "2.2e-12 %"
    (never "1e+02 %"); "n/a" when not finite."""
    v = 100.0 * float(fraction)
    if v != v or v in (float("inf"), float("-inf")):
        return "n/a"
    if v == 0.0:
        return "0 %"
    if abs(v) < 0.01:
        return f"{v:.2g} %"
    return f"{fmt_number(v, digits)} %"


def fmt_quantity(x: float, unit: str, digits: int = 3) -> str:
    """``x`` and its unit ("0.0049 m"); a missing value is "n/a" with no unit; a dimensionless
    unit ("-" or "") is not printed."""
    text = fmt_number(x, digits)
    if text == "n/a" or unit in ("-", ""):
        return text
    return f"{text} {unit}"


@dataclass(frozen=True)
class FigureRef:
    """A figure file on disk and its caption (``wide``: spans the page width; ``width_in``: its
    natural width in inches, the widest it is shown, 96 CSS px per inch)."""

    path: Path
    caption: str
    wide: bool = False
    width_in: float | None = None


_ID = re.compile(r'id="([^"]+)"')


def svg_for_inline(text: str, prefix: str) -> str:
    """An SVG file's markup ready to inline in HTML: from ``<svg`` on, every ``id`` (and each
    reference to it) prefixed with ``prefix`` so that several inline figures never share an id,
    and the fixed width/height replaced by the viewBox scaling to its container."""
    body = text[text.find("<svg"):]
    ids = set(_ID.findall(body))
    if ids:
        body = _ID.sub(lambda m: f'id="{prefix}{m.group(1)}"', body)
        body = re.sub(r'url\(#([^)]+)\)', lambda m: f"url(#{prefix}{m.group(1)})" if m.group(1) in ids
                      else m.group(0), body)
        body = re.sub(r'href="#([^"]+)"', lambda m: f'href="#{prefix}{m.group(1)}"' if m.group(1) in ids
                      else m.group(0), body)
    head_end = body.find(">")
    head = re.sub(r'\s(width|height)="[^"]*"', "", body[:head_end])
    return head + ' preserveAspectRatio="xMidYMid meet"' + body[head_end:]


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


@dataclass
class Report:
    title: str
    blocks: list[str] = field(default_factory=list)
    toc: list[tuple[int, str, str]] = field(default_factory=list)
    """(level, anchor, text) of every heading, in order."""
    n_figures: int = 0
    _abstract: str = ""

    def abstract(self, text: str, *, raw: bool = False) -> None:
        """The abstract, shown first (before the table of contents)."""
        self._abstract = text if raw else html.escape(text)

    def heading(self, text: str, level: int = 2, anchor: str | None = None) -> str:
        """Add a heading; returns its anchor (unique; from the text unless given)."""
        anchor = anchor or _slug(text)
        used = {a for _, a, _ in self.toc}
        base, i = anchor, 2
        while anchor in used:
            anchor, i = f"{base}-{i}", i + 1
        self.toc.append((level, anchor, text))
        self.blocks.append(f'<h{level} id="{html.escape(anchor)}">{html.escape(text)}</h{level}>')
        return anchor

    def paragraph(self, text: str, *, raw: bool = False, cls: str | None = None) -> None:
        c = f' class="{cls}"' if cls else ""
        self.blocks.append(f"<p{c}>{text if raw else html.escape(text)}</p>")

    def raw(self, markup: str) -> None:
        self.blocks.append(markup)

    def table(self, header: list[str], rows: list[list[object]], *, classes: list[list[str]] | None = None,
              caption: str | None = None, digits: int = 3, groups: list[tuple[str, int]] | None = None,
              compact: bool = False) -> None:
        """A table; float cells are right-aligned with ``digits`` significant digits (NaN: "n/a").

        ``groups``: a header row above ``header``, each ``(text, columns spanned)`` (e.g. a unit or
        a controller over its four joints). ``compact``: smaller type and padding, for wide number
        tables. Every table sits in a container that scrolls sideways if it is still wider than the
        page, so nothing is clipped.
        """
        out = [f'<div class="tablewrap"><table{" class=compact" if compact else ""}>' +
               (f"<caption>{html.escape(caption)}</caption>" if caption else "")]
        if groups:
            if sum(n for _, n in groups) != len(header):
                raise ValueError(f"header groups span {sum(n for _, n in groups)} columns, the header has "
                                 f"{len(header)}")
            out.append("<tr>" + "".join(f'<th colspan="{n}" class="group">{html.escape(t)}</th>' if n > 1 else
                                        f'<th class="group">{html.escape(t)}</th>' for t, n in groups) + "</tr>")
        starts: set[int] = set()
        if groups:
            col = 0
            for _, n in groups:
                if col:
                    starts.add(col)
                col += n
        out.append("<tr>" + "".join(f'<th class="gs">{html.escape(str(h))}</th>' if j in starts else
                                    f"<th>{html.escape(str(h))}</th>" for j, h in enumerate(header)) + "</tr>")
        for i, row in enumerate(rows):
            cells = []
            for j, cell in enumerate(row):
                cls = classes[i][j] if classes else ""
                if j in starts:
                    cls = (cls + " gs").strip()
                if isinstance(cell, float):
                    cls = (cls + " num").strip()
                    text = fmt_number(cell, digits)
                elif isinstance(cell, Markup):
                    text = str(cell)
                else:
                    text = html.escape(str(cell))
                cells.append(f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</table></div>")
        self.blocks.append("\n".join(out))

    def details(self, summary: str, body: str, *, raw: bool = False) -> None:
        """A collapsed block (HTML ``<details>``, no script): ``summary`` shown, ``body`` on click."""
        self.blocks.append(f"<details><summary>{html.escape(summary)}</summary>"
                           f"{body if raw else '<p>' + html.escape(body) + '</p>'}</details>")

    def figures(self, figs: list[FigureRef]) -> list[int]:
        """Add numbered figures (a grid; wide ones span it); returns their numbers."""
        items, numbers = [], []
        for f in figs:
            self.n_figures += 1
            n = self.n_figures
            numbers.append(n)
            data = Path(f.path).read_bytes()
            suffix = Path(f.path).suffix.lower()
            alt = html.escape(f.caption)
            if suffix == ".svg":
                body = svg_for_inline(data.decode("utf-8"), f"f{n}-")
                body = body.replace("<svg", f'<svg role="img" aria-label="{alt}"', 1)
            elif suffix in (".png", ".gif"):
                b64 = base64.b64encode(data).decode()
                body = f'<img alt="{alt}" src="data:image/{suffix[1:]};base64,{b64}">'
            else:  # pdf: a link, browsers do not inline it reliably
                b64 = base64.b64encode(data).decode()
                body = f'<a href="data:application/pdf;base64,{b64}">{Path(f.path).name}</a>'
            cls = ' class="wide"' if f.wide else ""
            style = f' style="max-width: {96 * f.width_in:.0f}px"' if f.width_in else ""
            items.append(f'<span id="at-fig-{n}"></span><figure id="fig-{n}"{cls}{style}>'
                         f'<a class="close" href="#at-fig-{n}">close</a>'
                         f'<a class="zoom" href="#fig-{n}" title="click to enlarge">{body}</a>'
                         f"<figcaption><b>Figure {n}.</b> {html.escape(f.caption)}</figcaption></figure>")
        self.blocks.append('<div class="grid">' + "\n".join(items) + "</div>")
        return numbers

    def _toc_html(self) -> str:
        if not self.toc:
            return ""
        out, depth = ['<nav class="toc"><b>Contents</b><ol>'], 2
        for level, anchor, text in self.toc:
            level = min(max(level, 2), 3)
            if level > depth:
                out.append("<ol>")
            elif level < depth:
                out.append("</ol></li>")
            elif len(out) > 1:
                out.append("</li>")
            depth = level
            out.append(f'<li><a href="#{html.escape(anchor)}">{html.escape(text)}</a>')
        out.append("</li>" + ("</ol></li>" if depth == 3 else "") + "</ol></nav>")
        return "".join(out)

    def write(self, path: Path) -> Path:
        abstract = f'<div class="abstract" id="abstract">{self._abstract}</div>' if self._abstract else ""
        doc = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
               "<meta name='viewport' content='width=device-width, initial-scale=1'>"
               f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>"
               f"<h1>{html.escape(self.title)}</h1>" + abstract + self._toc_html() + "\n".join(self.blocks) +
               "</body></html>\n")
        path.write_text(doc, encoding="utf-8")
        return path
