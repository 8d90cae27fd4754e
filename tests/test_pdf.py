"""The PDF of the book (``make pdf``): every figure of the book is in it, numbered, with the bibliography.

Marked ``pdf`` and deselected from the default run (a LaTeX build takes minutes): ``make pdf``
builds the PDF and then runs this test (``pytest -m pdf tests/test_pdf.py``).
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_tools"))
import figindex  # noqa: E402
import pdf  # noqa: E402

pytestmark = pytest.mark.pdf
PDF = pdf.pdf_path(ROOT / "_build" / "site")


@pytest.fixture(scope="module")
def text():
    assert PDF.exists(), f"{PDF} missing: run `make pdf`"
    return subprocess.run(["pdftotext", "-layout", str(PDF), "-"], capture_output=True, text=True, check=True).stdout


def test_every_figure_is_in_the_pdf_numbered(text):
    labels = list(figindex.figure_labels(ROOT))
    numbers = sorted({int(n) for n in re.findall(r"Figure (\d+):", text)})
    assert numbers == list(range(1, len(labels) + 1)), (numbers, len(labels))
    images = subprocess.run(["pdfimages", "-list", str(PDF)], capture_output=True, text=True, check=True).stdout
    assert len(images.strip().splitlines()) - 2 >= len(labels)      # two header lines, then one per image


def test_pdf_has_numbered_equations_and_the_bibliography(text):
    assert re.search(r"\(\s*12\s*\)", text)                       # equation numbers run through the book
    assert "Flapping strategies for flying formations" in text
    assert "Ramananarivo" in text and "Physical Review Fluids" in text    # the paper's references
    assert pdf.info(PDF)["pages"] > 20
