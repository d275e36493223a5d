"""Sphinx configuration: the user guide (Markdown, MyST), the API reference (autodoc with
numpydoc), the CLI reference (sphinx-click) and the pipeline-file reference, generated from
the pydantic models at build time. ``make docs`` builds it with warnings as errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("MPLBACKEND", "Agg")

import reference  # noqa: E402  (docs/reference.py: the generated pages)

from hp115id import __version__  # noqa: E402

project = "hp115id"
author = "hp115id developers"
release = version = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc",
              "sphinx.ext.intersphinx"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "README.md", "_generated"]
myst_heading_anchors = 3
autodoc_typehints = "none"  # numpydoc's sections say the types, with units
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "Flight-test records to derivatives and limit cycles",
                      "page_width": "1100px"}
suppress_warnings = ["myst.xref_missing"]
nitpicky = False


def _generate(app: object) -> None:
    out = HERE / "_generated"
    reference.write_pipeline_reference(out / "pipeline-keys.md")
    reference.write_cli_reference(out / "cli-commands.md")
    examples = out / "examples"
    examples.mkdir(parents=True, exist_ok=True)
    for script in sorted((ROOT / "examples").glob("*.py")):
        done = subprocess.run([sys.executable, str(script), str(examples)], cwd=examples,
                              capture_output=True, text=True, timeout=600)
        if done.returncode:
            raise RuntimeError(f"{script.name} failed:\n{done.stderr}")
        (examples / f"{script.stem}.out.txt").write_text(done.stdout, encoding="utf-8")


def setup(app: object) -> None:
    app.connect("builder-inited", _generate)  # type: ignore[attr-defined]
