"""Chapters read as prose (issue "The book on its libraries", item 3): in every chapter the code lines
are at most the prose lines and no code cell is longer than 25 lines.

Code lines: every non-empty line of a code cell, its comments and cell options (``:tags:``) included:
they are what a reader of the source meets between two paragraphs.  Prose lines: non-empty lines
outside code cells and the front matter.  ``NOT_YET`` lists the
chapters that do not have this form yet; the list may only shrink: a listed chapter that has it
fails the test until it is taken off.
"""

import re
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
MAX_CELL = 25
NOT_YET: set[str] = set()


def form(text: str):
    """(code lines, prose lines, longest code cell) of a MyST notebook's text."""
    lines = text.splitlines()
    start = lines.index("---", 1) + 1 if lines and lines[0] == "---" else 0
    code = prose = longest = cell = 0
    in_cell = False
    for line in lines[start:]:
        if in_cell:
            if line.strip() == "```":
                in_cell, longest = False, max(longest, cell)
            elif line.strip():
                code, cell = code + 1, cell + 1
        elif line.startswith("```{code-cell}"):
            in_cell, cell = True, 0
        elif line.strip():
            prose += 1
    return code, prose, longest


def test_the_count_reads_cells_prose_and_front_matter():
    text = "---\nkernelspec: {}\n---\n\n# Title\n\nTwo lines\nof prose.\n\n```{code-cell} ipython3\n:tags: [x]\n" \
           "# a comment\na = 1\n\nb = 2\n```\n\n```{code-cell} ipython3\nc = 3\n```\n```python\nnot a cell\n```\n"
    assert form(text) == (5, 6, 4)      # options and comments count; a plain ```python block is prose (shown, not run)


CHAPTERS = sorted(p.stem for p in BOOK.glob("*.md"))


@pytest.mark.parametrize("name", CHAPTERS)
def test_chapter_is_prose_first(name):
    code, prose, longest = form((BOOK / f"{name}.md").read_text())
    ok = code <= prose and longest <= MAX_CELL
    if name in NOT_YET:
        assert not ok, f"{name} now reads as prose ({code} code lines, {prose} prose lines, longest cell {longest}): " \
                       "take it off NOT_YET"
    else:
        assert ok, f"{name}: {code} code lines against {prose} prose lines, longest code cell {longest} lines " \
                   f"(at most {MAX_CELL}); move figure code into plotting functions and numbers into glue"


def test_not_yet_names_chapters():
    assert NOT_YET <= set(CHAPTERS)


PROSE_IN_CODE = re.compile(r"^[ \t]*(?:display\()?Markdown\(\s*f[\"']", re.M)   # a displayed f-string, not a glued value


@pytest.mark.parametrize("name", CHAPTERS)
def test_no_paragraph_is_built_in_code(name):
    """Results enter prose through glue; Markdown(...) in a chapter only displays a generated table, list
    or grid (a function's return value) or is a glued inline value, never a paragraph written as an
    f-string in a code cell."""
    hits = [m.group(0).strip() for m in PROSE_IN_CODE.finditer((BOOK / f"{name}.md").read_text())]
    assert not hits, f"{name}: prose built in code: {hits}; write it as Markdown with {{glue:text}} values"


def test_the_prose_rule_catches_an_f_string_paragraph():
    assert PROSE_IN_CODE.search('display(Markdown(f"With gamma = {g}"))')
    assert PROSE_IN_CODE.search("Markdown( f'a {b}')")
    assert PROSE_IN_CODE.search('x = 1\ndisplay(Markdown(\n    f"With these values"))')
    assert not PROSE_IN_CODE.search('glue("x", Markdown(f"$n^{k}$"), display=False)')   # an inline value
    assert not PROSE_IN_CODE.search("display(Markdown(figindex.summary(checks)))")
