"""The PDF shows what the HTML shows (book/_tools/pdfbook.py), checked on a small scratch book.

The scratch book has the book's shape: a landing page with sections, numbered parts, an unnumbered
back part, a hide-input code cell, a section whose content is HTML-only, a long table and a
bibliography.  Sphinx writes it as HTML and as LaTeX (no TeX needed); where XeLaTeX is installed
(``make latex``) the LaTeX is compiled too and its contents file and log are checked.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "book" / "_tools"))
import pdfbook  # noqa: E402

NB_HEAD = "---\njupytext:\n  text_representation:\n    format_name: myst\nkernelspec:\n  name: python3\n  display_name: Python 3\n---\n"
LONG = "a cell with a long sentence of words that no column of fixed width would hold on one line " * 2
FILES = {
    "conf.py": ("extensions = ['myst_nb', 'sphinx_external_toc', 'sphinx_multitoc_numbering', "
                "'sphinxcontrib.bibtex', 'pdfbook']\nexternal_toc_path = '_toc.yml'\nnb_execution_mode = 'off'\n"
                "bibtex_bibfiles = ['refs.bib']\nlatex_engine = 'xelatex'\n"
                "latex_documents = [('index', 'book.tex', 'Scratch', 'Someone', 'manual')]\n"),
    "_toc.yml": ("format: jb-book\nroot: index\nparts:\n"
                 "  - caption: First part\n    numbered: true\n    chapters: [{file: a}, {file: b}]\n"
                 "  - caption: Second part\n    numbered: true\n    chapters: [{file: c}]\n"
                 "  - caption: Back matter\n    chapters: [{file: refs}]\n"),
    "index.md": ("# Scratch book\n\nOpening words.\n\n## What was found\n\nA finding.\n\n## Every figure\n\n"
                 "```{only} html\nA gallery for the web only.\n```\n"),
    "a.md": NB_HEAD + ("# Chapter A\n\nSee {cite:p}`knuth`.\n\n## A section\n\n```{code-cell} ipython3\n:tags: [hide-input]\n"
                       "print('HIDDEN_SOURCE_MARKER')\n```\n\n```{code-cell} ipython3\nprint('SHOWN_SOURCE_MARKER')\n```\n"),
    "b.md": "# Chapter B\n\n| x | y | z |\n|---|---|---|\n" + "".join(f"| {k} | {LONG} | {LONG} |\n" for k in range(40)),
    "c.md": "# Chapter C\n\n## Its section\n\nText.\n",
    "refs.md": "# References\n\n```{bibliography}\n:all:\n```\n",
    "refs.bib": "@book{knuth, author = {Donald Knuth}, title = {The TeXbook}, year = {1984}, publisher = {AW}}\n",
}


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    from sphinx.application import Sphinx
    import yaml
    src = tmp_path_factory.mktemp("scratch")
    for name, text in FILES.items():
        (src / name).write_text(text)
    book = yaml.safe_load((Path(__file__).resolve().parents[1] / "_config.yml").read_text())
    with open(src / "conf.py", "a") as conf:   # the book's own LaTeX settings
        conf.write(f"latex_elements = {book['sphinx']['config']['latex_elements']!r}\n")
    out = {}
    for builder in ("html", "latex"):
        app = Sphinx(str(src), str(src), str(src / "_build" / builder), str(src / "_build" / f"{builder}-doctrees"),
                     builder, status=None, warning=None, freshenv=True)
        app.build()
        out[builder] = Path(app.outdir)
    return out


def html_chapter_numbers(html: Path) -> dict:
    """Title of each page -> its chapter number as the HTML prints it (None: unnumbered)."""
    out = {}
    for page in html.glob("*.html"):
        m = re.search(r"<h1>(?:<span class=\"section-number\">(\d+)\.\s*</span>)?(.*?)<a", page.read_text(), re.S)
        if m and page.stem != "index":
            out[m.group(2).strip()] = int(m.group(1)) if m.group(1) else None
    return out


def latex_chapter_numbers(tex: str) -> dict:
    """Title of each ``\\chapter`` -> the number LaTeX prints (report class: numbered while secnumdepth >= 0)."""
    out, secnumdepth, chapter = {}, 2, 0
    for m in re.finditer(r"\\setcounter\{(secnumdepth|chapter)\}\{(-?\d+)\}|\\chapter\{([^}]*)\}", tex):
        if m.group(1) == "secnumdepth":
            secnumdepth = int(m.group(2))
        elif m.group(1) == "chapter":
            chapter = int(m.group(2))
        elif secnumdepth >= 0:
            chapter += 1
            out[m.group(3)] = chapter
        else:
            out[m.group(3)] = None
    return out


def test_pdf_chapters_carry_the_html_numbers(scratch):
    html = html_chapter_numbers(scratch["html"])
    tex = (scratch["latex"] / "book.tex").read_text()
    assert html == {"Chapter A": 1, "Chapter B": 2, "Chapter C": 3, "References": None}
    latex = latex_chapter_numbers(tex)
    assert {k: latex[k] for k in html} == html
    # the landing page's sections are not numbered chapters; its HTML-only section is gone
    assert latex["What was found"] is None and "Every figure" not in latex
    parts = re.findall(r"\\part\{([^}]*)\}", tex)
    assert parts == ["First part", "Second part", "Back matter"]
    # the contents page is titled "Contents", not with the first part's caption (the book's latex_elements)
    assert r"\renewcommand{\contentsname}{Contents}\sphinxtableofcontents" in tex


def test_pdf_prints_only_the_code_the_html_shows(scratch):
    tex = (scratch["latex"] / "book.tex").read_text()
    html = (scratch["html"] / "a.html").read_text()
    assert "HIDDEN_SOURCE_MARKER" in html and "SHOWN_SOURCE_MARKER" in html   # folded in the HTML, and shown
    assert "HIDDEN" not in tex.replace("SHOWN", "")
    assert "SHOWN\\PYGZus{}SOURCE\\PYGZus{}MARKER" in tex


def test_pdf_tables_wrap_within_the_text_width(scratch):
    tex = (scratch["latex"] / "book.tex").read_text()
    spec = re.search(r"\\begin\{longtable\}(\[[^]]*\])?\{([^\n]*)\}\n", tex).group(2)
    widths = [int(a) for a, _ in re.findall(r"\\X\{(\d+)\}\{(\d+)\}", spec)]
    assert len(widths) == 3 and widths[0] < widths[1] == widths[2]


def test_pdf_bibliography_is_in_the_references_chapter(scratch):
    tex = (scratch["latex"] / "book.tex").read_text()
    refs, bib = tex.index(r"\chapter{References}"), tex.index(r"\begin{sphinxthebibliography}")
    assert refs < bib and r"\chapter" not in tex[refs + 10:bib]


def test_column_widths_follow_the_text_and_fit_the_line():
    pad, line = pdfbook.COLUMN_PAD, pdfbook.LINE_CHARS
    # a table narrower than the line: each column its longest text (at most 60 characters), in tenths
    assert pdfbook.column_widths([["a", "b" * 20], ["cc", "d b"]]) == [10 * (3 + pad), 10 * (21 + pad)]
    assert pdfbook.column_widths([["x  y", "z"], ["holds", ""]]) == [10 * (6 + pad), 10 * (2 + pad)]
    # wider than the line: every column keeps its longest word, the rest shares what is left
    words = " ".join(["word"] * 40)
    w = pdfbook.column_widths([["reproduced", words, words], ["corrected", words, "x"]])
    assert sum(w) == pytest.approx(10 * line, abs=2)
    assert w[0] == 10 * (11 + pad) and w[1] == w[2] > w[0]
    # a line too short for the words: the words win (the table is as narrow as it can be)
    assert pdfbook.column_widths([["a" * 50, "b" * 50, "c" * 50]]) == [10 * (51 + pad)] * 3


def test_table_cells_count_maths_as_printed():
    from docutils import nodes
    entry = nodes.entry("", nodes.paragraph("", "", nodes.Text("gap "), nodes.math("", r"\frac{a}{b}=\sigma_2")))
    assert pdfbook.cell_text(entry) == "gap xab= x2"   # \frac and \sigma one character each, a break after =


def test_long_dotted_names_may_break_after_their_dots():
    from docutils import nodes
    from docutils.utils import new_document
    doc = new_document("x")
    doc += nodes.paragraph("", "", nodes.emphasis("", "mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff"),
                           nodes.Text(" e.g. 0.49 stays."))
    pdfbook.break_dotted_names(doc)
    breaks = [n.astext() for n in doc.findall(nodes.raw)]
    assert breaks == [r"\allowbreak{}"] * 3
    assert doc.astext().replace(r"\allowbreak{}", "") == "mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff e.g. 0.49 stays."


def test_overfull_boxes_read_from_the_log():
    log = ("Overfull \\hbox (185.08858pt too wide) in alignment at lines 551--1360\n"
           "Overfull \\hbox (2.5pt too wide) in paragraph at lines 6486--6486\n"
           "Overfull \\vbox (30.0pt too high) has occurred while \\output is active\n"
           "Overfull \\hbox (5.00001pt too wide) in paragraph at lines 7--7\n")
    assert pdfbook.overfull_boxes(log) == [(185.08858, "in alignment at lines 551--1360"),
                                           (5.00001, "in paragraph at lines 7--7")]
    assert pdfbook.overfull_boxes(log, limit=200) == []


@pytest.mark.skipif(shutil.which("xelatex") is None, reason="XeLaTeX not installed (make latex)")
def test_scratch_pdf_numbers_chapters_as_the_html_and_fits_its_pages(scratch):
    latex = scratch["latex"]
    for _ in range(2):
        subprocess.run(["xelatex", "-interaction=nonstopmode", "book.tex"], cwd=latex, capture_output=True, timeout=300)
    toc = (latex / "book.toc").read_text()
    numbered = re.findall(r"\\contentsline \{chapter\}\{\\numberline \{(\d+)\}([^}]*)\}", toc)
    assert numbered == [("1", "Chapter A"), ("2", "Chapter B"), ("3", "Chapter C")]
    assert re.search(r"\\contentsline \{chapter\}\{References\}", toc)
    assert pdfbook.overfull_boxes((latex / "book.log").read_text(errors="replace")) == []
