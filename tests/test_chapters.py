"""Execute every chapter in quick mode (papermill), as `make book` does, and check its figures."""

import json
import re
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_tools"))
import build  # noqa: E402

NOTEBOOKS = [n for n in build.chapters() if build.is_notebook(n)]


@pytest.fixture(scope="session")
def executed(quick_book):
    """The shared quick-fidelity build (tests/conftest.py): every chapter executed by papermill."""
    return quick_book.site, quick_book.proc


def test_build_succeeded(executed):
    out, proc = executed
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_chapter_executed_with_figures(executed, name):
    out, proc = executed
    nb = nbformat.read(out / f"{name}.ipynb", as_version=4)
    assert nb.metadata["papermill"]["parameters"]["fidelity"] == "quick"
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            assert o.get("output_type") != "error", (name, o.get("ename"), o.get("evalue"))
    labels = re.findall(r'save_figure\(\s*fig\s*,\s*"([^"]+)"', (ROOT / "book" / f"{name}.md").read_text())
    for label in labels:
        f = out / "figures" / f"{label}.png"     # quick fidelity: PNG (and CSV), no PDF copy
        assert f.exists() and f.stat().st_size > 1000, f


def test_figure_metadata_carries_parameters(executed):
    from PIL import Image
    out, _ = executed
    pngs = sorted((out / "figures").glob("*.png"))
    assert pngs
    for png in pngs:
        meta = json.loads(Image.open(png).info["Description"])
        assert meta["label"] == png.stem and "parameters" in meta and meta["revision"]


def test_sources_have_no_outputs():
    assert not list((ROOT / "book").glob("*.ipynb")), "chapter sources are MyST text, never executed notebooks"
