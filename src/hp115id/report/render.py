"""Render a :class:`ReportContent` as one self-contained HTML file (figures inlined as SVG,
styles inline, no network) and as a PDF: the same HTML printed by WeasyPrint with its print
styles (A4, tables that fit the page or split across pages, figures as vector graphics)."""

from __future__ import annotations

import re
from importlib.metadata import version
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, select_autoescape

from hp115id.io import atomic_write, write_text_atomic
from hp115id.report.content import ReportContent

#: tables with more columns than this are printed on landscape pages, in a smaller font
WIDE_COLUMNS = 8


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


def html_text(content: ReportContent, linked_figures: bool = False) -> str:
    """The report as one self-contained HTML page (screen and print styles); with
    ``linked_figures`` the figures are ``<img>`` elements naming their SVG files instead
    (what the PDF is printed from: WeasyPrint draws them as the same vector graphics, but
    does not run its HTML style cascade over every element of every inlined figure, a fifth
    of a report's printing)."""
    env = Environment(loader=PackageLoader("hp115id.report", "templates"),
                      autoescape=select_autoescape(["html", "j2"]))
    template = env.get_template("report.html.j2")
    links = {f.number: Path(f.svg).resolve().as_uri() for f in content.figures
             } if linked_figures else {}
    svgs = {} if linked_figures else {f.number: inline_svg(f.svg) for f in content.figures}
    return template.render(report=content, svgs=svgs, links=links, version=version("hp115id"),
                           wide_columns=WIDE_COLUMNS)


def render_html(content: ReportContent, out: Path) -> None:
    """Write the HTML report (atomically)."""
    write_text_atomic(out, html_text(content))


def render_pdf(content: ReportContent, out: Path) -> int:
    """Print the HTML report to PDF (atomically) with WeasyPrint: A4, text wrapped in its
    cells, tables split across pages with their headers repeated, tables of more than
    :data:`WIDE_COLUMNS` columns on landscape pages, figures as vector graphics. Returns the
    number of pages."""
    document = print_document(content)
    with atomic_write(out, "wb") as handle:
        document.write_pdf(handle)
    return len(document.pages)


def print_document(content: ReportContent) -> Any:
    """The laid-out print document (:class:`weasyprint.Document`), for writing or checking."""
    return load_printer()(string=html_text(content, linked_figures=True),
                          base_url=str(Path.cwd())).render()


def load_printer() -> Any:
    """WeasyPrint's ``HTML``, imported quietly (its notice that a future version needs
    HarfBuzz-Subset, and its and fontTools' log below errors). About 1.6 s to import, 3.6 s
    on a fresh checkout: the parallel pipeline imports it once before it forks its workers
    when a report is among the stages (:func:`hp115id.pipeline_scheduler.preload`)."""
    import logging
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from weasyprint import HTML

    logging.getLogger("weasyprint").setLevel(logging.ERROR)
    logging.getLogger("fontTools").setLevel(logging.ERROR)
    return HTML
