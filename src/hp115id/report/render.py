"""Render a :class:`ReportContent` as one self-contained HTML file (figures inlined as SVG,
styles inline, no network) and as a PDF (matplotlib ``PdfPages``: a title page with the
headline table, one page per table and one per figure)."""

from __future__ import annotations

import re
import textwrap
from importlib.metadata import version
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
from jinja2 import Environment, PackageLoader, select_autoescape
from matplotlib.backends.backend_pdf import PdfPages

from hp115id.io import atomic_write, write_text_atomic
from hp115id.report.content import ReportContent, TableItem

A4 = (8.27, 11.69)


def inline_svg(path: Path) -> str:
    """An SVG file's ``<svg>`` element, without the XML prolog and doctype, with its ids
    prefixed so several figures can share one page."""
    text = path.read_text(encoding="utf-8")
    start = text.find("<svg")
    svg = text[start:] if start >= 0 else text
    prefix = re.sub(r"\W", "_", path.stem) + "-"
    svg = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}{m.group(1)}"', svg)
    svg = re.sub(r'url\(#([^)]+)\)', lambda m: f"url(#{prefix}{m.group(1)})", svg)
    return re.sub(r'xlink:href="#([^"]+)"', lambda m: f'xlink:href="#{prefix}{m.group(1)}"',
                  re.sub(r'(?<!:)href="#([^"]+)"', lambda m: f'href="#{prefix}{m.group(1)}"',
                         svg))


def render_html(content: ReportContent, out: Path) -> None:
    """Write the HTML report (atomically)."""
    env = Environment(loader=PackageLoader("hp115id.report", "templates"),
                      autoescape=select_autoescape(["html", "j2"]))
    template = env.get_template("report.html.j2")
    svgs = {f.number: inline_svg(f.svg) for f in content.figures}
    write_text_atomic(out, template.render(report=content, svgs=svgs,
                                           version=version("hp115id")))


def _wrap(text: str, width: int = 95) -> str:
    return "\n".join(textwrap.wrap(text, width))


def _table_page(pdf: PdfPages, title: str, header: list[str], rows: list[list[str]],
                note: str = "") -> None:
    fig = plt.figure(figsize=A4)
    fig.text(0.06, 0.95, _wrap(title, 90), fontsize=10, va="top", weight="bold")
    ax = fig.add_axes((0.04, 0.08, 0.92, 0.8))
    ax.axis("off")
    if rows:
        table = ax.table(cellText=rows, colLabels=header, loc="upper center",
                         cellLoc="left")
        table.auto_set_font_size(False)
        table.set_fontsize(7 if len(header) <= 6 else 5.5)
        table.scale(1.0, 1.3)
    if note:
        fig.text(0.06, 0.04, _wrap(note, 110), fontsize=6.5, color="#555")
    pdf.savefig(fig)
    plt.close(fig)


def render_pdf(content: ReportContent, out: Path) -> int:
    """Write the PDF report (atomically); returns the number of pages."""
    pages = 0
    with atomic_write(out, "wb") as handle, PdfPages(handle) as pdf:
        rows = [[h.label, f"{h.value} {h.unit}".strip(), _wrap(h.command, 60)]
                for h in content.headline]
        _table_page(pdf, f"{content.title}\n\n{_wrap(content.intro)}\n\nHeadline numbers",
                    ["quantity", "value", "reproduce with"], rows,
                    f"Pipeline {content.config}: every figure, table and number is read from "
                    "the files its stage wrote.")
        pages += 1
        for t in content.tables:
            _table_page(pdf, _caption("Table", t), t.header, t.rows, f"From {t.source}")
            pages += 1
        for f in content.figures:
            fig = plt.figure(figsize=A4)
            image = mpimg.imread(f.png)
            ax = fig.add_axes((0.04, 0.2, 0.92, 0.75))
            ax.imshow(image)
            ax.axis("off")
            fig.text(0.06, 0.16, _wrap(f"Figure {f.number}. {f.caption} (paper: {f.paper})",
                                       100), fontsize=9, va="top")
            fig.text(0.06, 0.05, _wrap(f"Drawn by {f.source}", 110), fontsize=6.5,
                     color="#555")
            pdf.savefig(fig)
            plt.close(fig)
            pages += 1
    return pages


def _caption(kind: str, t: TableItem) -> str:
    return f"{kind} {t.number}. {t.caption} (paper: {t.paper})"
