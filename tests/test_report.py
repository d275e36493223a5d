"""Reports: built only from saved stage outputs, valid and self-contained HTML that renders in
headless Chromium, a PDF printed from it whose text stays inside its cells and pages."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hp115id.app.pipeline_tasks import run_stage_task
from hp115id.errors import InputFileError
from hp115id.pipeline import Pipeline
from hp115id.report.content import (
    FigureItem,
    HeadlineItem,
    ReportContent,
    Section,
    TableItem,
    gather,
)
from hp115id.report.render import inline_svg
from tests.conftest import HP115_TOML, ROOT

RAW = ROOT / "data" / "raw" / "hp115"
VOID = {"meta", "br", "hr", "img", "input", "link", "area", "base", "col", "embed",
        "source", "track", "wbr"}

PIPELINE = f'''name = "r"
aircraft = "{HP115_TOML}"

[stages.modes]
task = "modes"
out = "{{proc}}/modes.csv"
code = ["modes"]
args.aircraft = "{{aircraft}}"
args.alpha_deg_from = 10
args.alpha_deg_to = 30
args.points = 21
args.out = "{{out}}"

[stages.fig12]
task = "plot_modes"
args = {{ sweeps = ["flight={{stage.modes}}"], out = "{{reports}}/figures/fig12" }}
out = "{{reports}}/figures/fig12.png"
code = ["report"]

[stages.cycle]
task = "limit_cycle"
args = {{ aircraft = "{{aircraft}}", alpha_deg = 21, out = "{{out}}" }}
out = "{{proc}}/cycle.json"
code = ["limitcycle"]

[stages.extrapolate]
task = "extrapolate"
args = {{ record = "{RAW}/growth_flight_a21.csv", out_file = "{{out}}" }}
out = "{{proc}}/extrapolate.json"
code = ["limitcycle"]

[stages.extrapolation_table]
task = "figure"
out = "{{reports}}/figures/extrapolation.md"
code = ["report"]
[stages.extrapolation_table.args]
kind = "extrapolation-table"
extrapolation_files = ["{{stage.extrapolate}}"]
out = "{{reports}}/figures/extrapolation"

[stages.report]
task = "report"
args = {{ config = "{{config}}", headline = "{{out}}" }}
out = "{{reports}}/r_headline.md"
needs = ["{{stage.fig12}}", "{{stage.extrapolation_table}}", "{{stage.cycle}}"]
code = ["report"]

[report]
title = "Test report"
html = "reports/r.html"
pdf = "reports/r.pdf"
intro = "A small pipeline."
[report.sections]
"Modes" = "Linear roots."
[[report.figures]]
stage = "fig12"
section = "Modes"
paper = "Fig. 12"
caption = "Dutch-roll frequency and damping."
[[report.tables]]
stage = "extrapolation_table"
section = "Modes"
caption = "Extrapolation."
[[report.headline]]
label = "Sideslip amplitude at 21 deg"
stage = "cycle"
key = "cycles.0.sigma_s_rad"
format = "{{:.4f}}"
unit = "rad"
'''


class Checker(HTMLParser):
    """Balanced tags, and every reference internal."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.external: list[str] = []
        self.counts: dict[str, int] = {}

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.counts[tag] = self.counts.get(tag, 0) + 1
        for name, value in attrs:
            if name in ("src", "href", "xlink:href") and value and not value.startswith("#"):
                self.external.append(f"{tag} {name}={value}")
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.counts[tag] = self.counts.get(tag, 0) + 1
        for name, value in attrs:
            if name in ("src", "href", "xlink:href") and value and not value.startswith("#"):
                self.external.append(f"{tag} {name}={value}")

    def handle_endtag(self, tag: str) -> None:
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            return
        self.stack.pop()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Pipeline]:
    import os

    folder = tmp_path_factory.mktemp("report")
    (folder / "p.toml").write_text(PIPELINE)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        pipe = Pipeline.load(Path("p.toml"))
        reports = pipe.run(run_stage_task, quiet=True)
        assert all(r.status == "ran" for r in reports), [(r.name, r.message) for r in reports]
    finally:
        os.chdir(cwd)
    return folder, pipe


def test_html_is_valid_self_contained_and_from_the_stage_outputs(
        built: tuple[Path, Pipeline]) -> None:
    folder, _ = built
    html = (folder / "reports" / "r.html").read_text(encoding="utf-8")
    checker = Checker()
    checker.feed(html)
    assert not checker.errors, checker.errors[:5]
    assert checker.stack == []
    assert checker.external == []  # no network, no files beside it
    assert "<script" not in html and "<link" not in html
    assert checker.counts.get("figure") == 1 and checker.counts.get("svg") == 1
    # The figure is the SVG its stage drew, inlined.
    assert inline_svg(folder / "reports" / "figures" / "fig12.svg") in html
    # The headline number is the stage's JSON value, with the stage's command beside it.
    cycle = json.loads((folder / "data/processed/r/cycle.json").read_text())
    assert f"{cycle['cycles'][0]['sigma_s_rad']:.4f} rad" in html
    assert "hp115id run p.toml --stage cycle --force" in html
    # Tables come from the stage's Markdown, row by row.
    md = (folder / "reports/figures/extrapolation.md").read_text()
    first_row = [c.strip() for c in md.splitlines()[2].strip("|").split("|")]
    assert all(f"<td>{c}</td>" in html for c in first_row)


def test_the_template_types_no_numbers() -> None:
    template = (ROOT / "src/hp115id/report/templates/report.html.j2").read_text()
    body = re.sub(r"<style>.*?</style>", "", template, flags=re.S)
    body = re.sub(r"\{[{%].*?[%}]\}", "", body)  # template expressions
    for literal in ("h1", "h2", "utf-8", "initial-scale=1", "hp115id"):  # markup, not data
        body = body.replace(literal, "")
    assert not re.findall(r"\d", body)


def test_pdf_is_the_printed_html_with_every_table_and_figure(
        built: tuple[Path, Pipeline]) -> None:
    import pypdfium2 as pdfium

    folder, _ = built
    pdf = pdfium.PdfDocument(folder / "reports" / "r.pdf")
    text = "".join(pdf[i].get_textpage().get_text_range() for i in range(len(pdf)))
    assert "Test report" in text and "Headline numbers" in text
    assert "Table 1." in text and "Figure 1." in text
    assert re.search(r"page 1 of \d+", text)


def _hard_report(tmp_path: Path) -> ReportContent:
    """A report built to overflow: a long title and intro, commands with no spaces to break
    at, a 17-column table of long headers and cells, a figure."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1], label="a line")
    ax.set_xlabel("time [s]")
    ax.legend()
    svg, png = tmp_path / "f.svg", tmp_path / "f.png"
    fig.savefig(svg)
    fig.savefig(png)
    plt.close(fig)
    long = "hp115id run pipelines/hp115.toml --stage limit_cycle_exact_at_twenty_one_degrees_" \
           "with_a_name_far_longer_than_any_column_of_any_table_could_hold_on_one_line --force"
    headline = [HeadlineItem(f"Limit cycle at 21 deg, sideslip amplitude (exact orbit {k})",
                             "12.3456789", "deg", long) for k in range(6)]
    header = ["parameter", *[f"OE, artificial stabilization {k} se (corrected)"
                             for k in range(16)]]
    rows = [[f"Meta_{r}", *[f"-12.81010 (0.00595) {k}" for k in range(15)], long]
            for r in range(40)]
    narrow = TableItem(1, "t1", "A narrow table", "Table 2", ["a", "b"], [["1", "2"]], long)
    wide = TableItem(2, "t2", "A wide table " * 8, "not in the paper", header, rows, long)
    figure = FigureItem(1, "f", "A figure " * 10, "Fig. 13", svg, png, long)
    title = "Real flight data: SIDPAC's Twin Otter, FVSysID's ATTAS and turbulence case, " * 2
    return ReportContent(title, "An introduction that goes on. " * 30, headline,
                         [Section("Section " * 6, "text " * 80, [figure], [narrow, wide])],
                         "hard", "pipelines/hard.toml")


def test_pdf_text_stays_inside_its_cells_and_pages(tmp_path: Path) -> None:
    """Lay the hard report out and check every line of text against the table cell that holds
    it and the page; then render the pages and check the text's boxes lie on them."""
    import pypdfium2 as pdfium
    from weasyprint.formatting_structure import boxes

    from hp115id.report.render import print_document, render_pdf

    content = _hard_report(tmp_path)
    document = print_document(content)
    cells = checked = 0
    for page in document.pages:
        root = page._page_box
        inside = (root.content_box_x() - 0.5, root.content_box_x() + root.width + 0.5)
        for box in root.descendants():
            if isinstance(box, boxes.TextBox) and box.text.strip():  # within the margins
                assert inside[0] <= box.position_x, box.text
                assert box.position_x + box.width <= inside[1], box.text
            if not isinstance(box, boxes.TableCellBox):
                continue
            cells += 1
            left = box.border_box_x()
            right = left + box.border_width()
            for text in box.descendants():
                if isinstance(text, boxes.TextBox) and text.text.strip():
                    checked += 1
                    assert left - 0.5 <= text.position_x, text.text
                    assert text.position_x + text.width <= right + 0.5, text.text
    assert cells > 17 * 40 and checked > cells
    out = tmp_path / "hard.pdf"
    pages = render_pdf(content, out)
    pdf = pdfium.PdfDocument(out)
    assert len(pdf) == pages >= 3
    for i in range(pages):
        page = pdf[i]
        width, height = page.get_size()
        bitmap = page.render(scale=0.5).to_numpy()
        assert bitmap.min() < 128  # something is drawn
        textpage = page.get_textpage()
        for k in range(textpage.count_chars()):
            x0, y0, x1, y1 = textpage.get_charbox(k)
            assert -1 <= x0 and x1 <= width + 1 and -1 <= y0 and y1 <= height + 1


def test_missing_stage_output_is_a_clear_error(built: tuple[Path, Pipeline],
                                               tmp_path: Path) -> None:
    import os

    (tmp_path / "p.toml").write_text(PIPELINE)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with pytest.raises(InputFileError, match="run stage fig12 first"):
            gather(Pipeline.load(Path("p.toml")))
    finally:
        os.chdir(cwd)


def test_renders_in_headless_chromium(built: tuple[Path, Pipeline]) -> None:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium not installed (Debian: apt-get install chromium; see "
                    "docs/getting-started.md)")
    folder, _ = built
    page = (folder / "reports" / "r.html").resolve()
    done = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                           "--enable-logging=stderr", "--v=0", "--dump-dom",
                           page.as_uri()], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "<figure" in done.stdout and "Test report" in done.stdout
    console_errors = [ln for ln in done.stderr.splitlines()
                      if "CONSOLE" in ln and ("Uncaught" in ln or "Error" in ln)]
    assert not console_errors, console_errors


def test_readme_shows_the_current_headline_table() -> None:
    generated = ROOT / "reports" / "hp115_headline.md"
    if not generated.is_file():
        pytest.skip("reports/hp115_headline.md not built (make all writes it)")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for line in generated.read_text(encoding="utf-8").splitlines()[2:]:
        label, value = [c.strip() for c in line.strip("|").split("|")][:2]
        assert f"| {label} | {value} |" in readme, line


def test_figure_text_stays_text_in_the_svg(tmp_path: Path) -> None:
    """Labels are written as SVG text, not one path per glyph: selectable and searchable in
    the HTML and the PDF, and a tenth of the elements for WeasyPrint to draw (the HP 115
    report printed in 7.6 s instead of 10.7). The global rc setting is left as it was."""
    import matplotlib.pyplot as plt

    from hp115id.report.figures import save_figure

    before = plt.rcParams["svg.fonttype"]
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("sideslip β [deg]")
    svg, png = (p for p in sorted(save_figure(fig, tmp_path / "f"), key=lambda p: p.suffix,
                                  reverse=True))
    text = svg.read_text(encoding="utf-8")
    assert "sideslip β [deg]" in text and "<text" in text
    assert 'id="DejaVuSans-' not in text and png.stat().st_size > 0  # no glyph paths
    assert plt.rcParams["svg.fonttype"] == before


def test_both_files_share_one_tight_box_and_the_svgs_text_fits(tmp_path: Path) -> None:
    """save_figure finds the tight box once, with unhinted text (which measures the same at
    both resolutions): the PNG and the SVG are the same size in inches, and the SVG's box
    holds what matplotlib's own tight search finds for an SVG, for titles whose hinted width
    at 130 dpi is narrower (8 points) or wider (12 points) than at the SVG's 72 dpi."""
    import re

    import matplotlib.pyplot as plt
    from PIL import Image

    from hp115id.report.figures import DPI, save_figure

    def points(path: Path) -> tuple[float, float]:
        found = re.search(r'width="([\d.]+)pt" height="([\d.]+)pt"', path.read_text())
        assert found is not None
        return float(found.group(1)), float(found.group(2))

    for size in (8, 12):
        def figure(size: int = size) -> Any:
            fig, axes = plt.subplots(2, 2, figsize=(9, 6))
            for ax in axes.flat:
                ax.plot([0, 1], [0, 1], label="a line")
                ax.set_xlabel("frequency [Hz]")
                ax.legend()
            fig.suptitle("Fourier-domain fit: magnitudes of the transformed equations "
                         "(regression) and outputs (output error) over 0.1-1.5 Hz (cf. "
                         "SIDPAC example 7.1)", fontsize=size)
            return fig

        own_svg = tmp_path / f"own{size}.svg"
        own = figure()
        own.savefig(own_svg, dpi=DPI, bbox_inches="tight")
        plt.close(own)
        png, svg = sorted(save_figure(figure(), tmp_path / f"f{size}"), key=lambda p: p.suffix)
        width, height = points(svg)
        pixels = Image.open(png).size
        assert width == pytest.approx(72 * pixels[0] / DPI, abs=1.0)
        assert height == pytest.approx(72 * pixels[1] / DPI, abs=1.0)
        own_width, own_height = points(own_svg)
        assert width >= own_width - 1.0 and height >= own_height - 1.0
    plt.close("all")


def test_long_lines_are_simplified_in_the_svg_only(tmp_path: Path) -> None:
    """A record's thousands of samples per line are simplified to half a point in the SVG
    (smaller files, quicker PDFs); the PNG and the global rc settings are as matplotlib's."""
    import matplotlib.pyplot as plt

    from hp115id.report.figures import save_figure

    before = plt.rcParams["path.simplify_threshold"]
    t = np.linspace(0.0, 30.0, 3000)
    noisy = np.sin(t) + 0.05 * np.random.default_rng(0).normal(size=t.size)

    def figure() -> Any:
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(t, noisy)
        ax.set_xlabel("time [s]")
        return fig

    default = tmp_path / "default.svg"
    figure().savefig(default, format="svg", dpi=130, bbox_inches="tight")
    svg = next(p for p in save_figure(figure(), tmp_path / "f") if p.suffix == ".svg")
    assert svg.stat().st_size < 0.8 * default.stat().st_size
    assert plt.rcParams["path.simplify_threshold"] == before
    plt.close("all")
