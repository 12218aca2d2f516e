"""Checks of the notebooks as files: each ``.ipynb`` agrees with its jupytext ``.py`` pair.

The ``.py`` (jupytext percent format) and the executed ``.ipynb`` are two views of one
notebook; ``make notebooks`` syncs them (the newer side wins) and executes. These tests
fail when a pair disagrees, and guard what makes the committed notebooks easy to open
and review: the kernelspec JupyterLab writes, nbval cell tags instead of comments, no
embedded copy of the GIFs, a closing conclusion, a size under 300 KB.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
IPYNB = sorted(NOTEBOOKS.glob("*.ipynb"))
MAX_BYTES = 300_000


def _cells(notebook) -> list[tuple[str, str, list[str]]]:
    return [(c.cell_type, c.source.strip(), list(c.metadata.get("tags", []))) for c in notebook.cells]


def test_every_notebook_has_a_pair():
    assert IPYNB, "no notebooks found"
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.py")) == [p.stem for p in IPYNB]


@pytest.mark.parametrize("path", IPYNB, ids=lambda p: p.stem)
def test_pair_agrees(path):
    nb = jupytext.read(path)
    py = jupytext.read(path.with_suffix(".py"))
    assert nb.metadata["jupytext"]["formats"] == "ipynb,py:percent"
    assert _cells(py) == _cells(nb), f"{path.name} and its .py differ: run `make notebooks` (or jupytext --sync)"
    assert "kernelspec" not in py.metadata  # the script carries no notebook metadata (pyproject.toml's filter)
    config = tomllib.loads((NOTEBOOKS.parent / "pyproject.toml").read_text())["tool"]["jupytext"]
    assert config == {"formats": "ipynb,py:percent", "notebook_metadata_filter": "-all"}


@pytest.mark.parametrize("path", IPYNB, ids=lambda p: p.stem)
def test_notebook_hygiene(path):
    raw = json.loads(path.read_text())
    assert path.stat().st_size < MAX_BYTES, f"{path.name} is {path.stat().st_size} bytes"
    assert raw["metadata"]["kernelspec"] == {"display_name": "Python 3 (ipykernel)", "language": "python",
                                             "name": "python3"}
    code = [c for c in raw["cells"] if c["cell_type"] == "code"]
    assert all(c.get("outputs") or c.get("execution_count") for c in code), "the notebook is not executed"
    assert not any("NBVAL" in "".join(c["source"]) for c in code), "use the nbval-ignore-output cell tag"
    assert not any("image/gif" in o.get("data", {}) for c in code for o in c.get("outputs", []))
    assert raw["cells"][-1]["cell_type"] == "markdown", "end on a conclusion"
