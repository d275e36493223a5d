"""What the study tasks (``coupling-study``, ``model-support``, ``coupled-cycles``) share:
their outputs checked before they run, then their result, table and figure written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hp115id.app import output, writable, write_json
from hp115id.app.figure_tasks import write_table


def study_outputs(out_file: str | Path | None, table: str | Path | None,
                  plot: str | Path | None) -> None:
    """A study's outputs checked before it runs: ``--out`` (JSON), ``--table`` (Markdown and
    CSV beside it), ``--plot`` (PNG and SVG)."""
    if out_file is not None:
        output(out_file, (".json",))
    if table is not None:
        output(table, (".md", ".csv"), "--table")
    if plot is not None:
        writable(Path(plot).with_suffix(".png"))


def write_study(result: Any, out_file: str | Path | None, table: str | Path | None,
                plot: str | Path | None, float_format: str) -> list[Path]:
    """Write a study's result (JSON), its table (``result.to_frame()``, Markdown and CSV)
    and its figure (``result.plot()``), each where asked; the files written."""
    written = write_json(result, out_file)
    if table is not None:
        written += write_table(result.to_frame(), Path(table).with_suffix(""), float_format)
    if plot is not None:
        from hp115id.report.figures import save_figure

        written += save_figure(result.plot(), Path(plot))
    return written
