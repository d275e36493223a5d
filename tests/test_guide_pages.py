"""The user guide's Python snippets run, in order, against the bundled data (as a reader
copies them, from the repository's folder)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import pytest

from tests.conftest import ROOT

matplotlib.use("Agg")
PAGES = ["own-aircraft.md", "own-limit-cycles.md", "estimation.md"]


@pytest.mark.parametrize("page", PAGES)
def test_every_snippet_of_the_page_runs(page: str, monkeypatch: pytest.MonkeyPatch) -> None:
    text = (ROOT / "docs" / "guide" / page).read_text(encoding="utf-8")
    snippets = re.findall(r"```python\n(.*?)```", text, re.S)
    assert snippets, f"{page} has no Python snippets"
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {"__name__": "guide"}
    for k, code in enumerate(snippets, 1):
        exec(compile(code, f"{page}, snippet {k}", "exec"), namespace)
    assert Path(ROOT / "docs" / "guide" / page).is_file()
