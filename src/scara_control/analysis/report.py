"""A self-contained HTML report: sections of text, tables and figures (embedded as base64 or SVG).

Deliberately small: a :class:`Report` collects blocks in order and :meth:`Report.write` renders
one HTML file that needs nothing else (no external CSS, scripts or image files).
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Report", "FigureRef"]

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1250px;
       color: #222; line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.86em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
td.num { text-align: right; font-family: Menlo, Consolas, monospace; }
.holds { background: #d9f2d9; font-weight: bold; }
.fails { background: #f6d5d5; font-weight: bold; }
.depends { background: #fbf0c8; font-weight: bold; }
.grid { display: flex; flex-wrap: wrap; gap: 10px; }
figure { margin: 0; width: 400px; }
figure.wide { width: 820px; }
figure img, figure svg { width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.8em; color: #555; }
.note { background: #f7f7f7; border-left: 4px solid #999; padding: .5em 1em; }
code { background: #f3f3f3; padding: 0 3px; }
"""


@dataclass(frozen=True)
class FigureRef:
    """A figure file on disk and its caption."""

    path: Path
    caption: str
    wide: bool = False


@dataclass
class Report:
    title: str
    blocks: list[str] = field(default_factory=list)

    def heading(self, text: str, level: int = 2, anchor: str | None = None) -> None:
        a = f' id="{html.escape(anchor)}"' if anchor else ""
        self.blocks.append(f"<h{level}{a}>{html.escape(text)}</h{level}>")

    def paragraph(self, text: str, *, raw: bool = False, cls: str | None = None) -> None:
        c = f' class="{cls}"' if cls else ""
        self.blocks.append(f"<p{c}>{text if raw else html.escape(text)}</p>")

    def raw(self, markup: str) -> None:
        self.blocks.append(markup)

    def table(self, header: list[str], rows: list[list[object]], *, classes: list[list[str]] | None = None) -> None:
        out = ["<table><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in header) + "</tr>"]
        for i, row in enumerate(rows):
            cells = []
            for j, cell in enumerate(row):
                cls = classes[i][j] if classes else ""
                if isinstance(cell, float):
                    cls = (cls + " num").strip()
                    text = "n/a" if cell != cell else f"{cell:.3g}"
                else:
                    text = html.escape(str(cell))
                cells.append(f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</table>")
        self.blocks.append("\n".join(out))

    def figures(self, figs: list[FigureRef]) -> None:
        items = []
        for f in figs:
            data = Path(f.path).read_bytes()
            suffix = Path(f.path).suffix.lower()
            b64 = base64.b64encode(data).decode()
            alt = html.escape(f.caption)
            if suffix == ".svg":
                body = data.decode("utf-8")
                body = body[body.find("<svg"):]
            elif suffix in (".png", ".gif"):
                body = f'<img alt="{alt}" src="data:image/{suffix[1:]};base64,{b64}">'
            else:  # pdf: link, browsers do not inline it reliably
                body = f'<a href="data:application/pdf;base64,{b64}">{Path(f.path).name}</a>'
            cls = ' class="wide"' if f.wide else ""
            items.append(f"<figure{cls}>{body}<figcaption>{html.escape(f.caption)}</figcaption></figure>")
        self.blocks.append('<div class="grid">' + "\n".join(items) + "</div>")

    def write(self, path: Path) -> Path:
        doc = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
               f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>"
               f"<h1>{html.escape(self.title)}</h1>" + "\n".join(self.blocks) + "</body></html>\n")
        path.write_text(doc, encoding="utf-8")
        return path
