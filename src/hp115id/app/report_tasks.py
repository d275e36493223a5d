"""The ``report`` task: a pipeline's HTML and PDF report from what its stages wrote."""

from __future__ import annotations

from pathlib import Path

from hp115id.app import Outcome


def report(config: str | Path, headline: str | Path | None = None,
           quiet: bool = False) -> Outcome:
    """Write the pipeline's self-contained HTML report (figures as SVG) and its PDF."""
    from hp115id.app import output
    from hp115id.pipeline import Pipeline
    from hp115id.report.content import gather, headline_markdown
    from hp115id.report.render import render_html, render_pdf

    if headline is not None:
        output(headline, (".md",))
    pipe = Pipeline.load(Path(config))
    content = gather(pipe)
    assert pipe.config.report is not None
    html = pipe.config.resolve(pipe.config.report.html)
    pdf = pipe.config.resolve(pipe.config.report.pdf)
    render_html(content, html)
    pages = render_pdf(content, pdf)
    written = [html, pdf]
    if headline is not None:
        from hp115id.io import write_text_atomic

        write_text_atomic(headline, headline_markdown(content))
        written.append(Path(headline))
    return Outcome(content, written,
                   [f"wrote {html} ({len(content.figures)} figures, {len(content.tables)} "
                    f"tables) and {pdf} ({pages} pages)"])
