"""The chapters' checked-claims helper: verdicts, tolerances and a table that keeps maths in its cells."""

import math

import pytest
from markdown_it import MarkdownIt

from flapping_formations.plotting.claims import Claims


def _cells(table):
    """Parse ``table`` with a GFM-table Markdown parser and return the body rows' cell texts."""
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(table)
    rows, row = [], None
    for i, t in enumerate(tokens):
        if t.type == "tr_open":
            row = []
        elif t.type == "inline" and row is not None:
            row.append(t.content)
        elif t.type == "tr_close":
            rows.append(row)
            row = None
    return rows[1:]


def test_a_pipe_in_maths_stays_in_its_cell():
    c = Claims()
    c.holds("the largest $|\\mu|$ is below 1", True, "$|\\mu| = 0.5$ | one more bar")
    (row,) = _cells(c.table())
    assert len(row) == 3
    assert row[0] == "the largest $|\\mu|$ is below 1"
    assert row[2] == "$|\\mu| = 0.5$ | one more bar"


def test_close_uses_absolute_plus_relative_tolerance():
    c = Claims()
    assert c.close("inside", 1.0 + 0.9e-6, 1.0, rtol=1e-6)
    assert not c.close("outside", 1.0 + 1.1e-6, 1.0, rtol=1e-6)
    assert c.close("absolute near zero", 3e-13, 0.0, atol=1e-12)
    assert c.close("both", 2.0 + 1.5e-6, 2.0, rtol=5e-7, atol=1e-6)   # 1.5e-6 <= 1e-6 + 1e-6
    assert [x.holds for x in c] == [True, False, True, True]
    assert not c.all_hold and [x.text for x in c.failed] == ["outside"]


@pytest.mark.parametrize("value, reference", [(math.nan, 1.0), (1.0, math.nan), (math.inf, math.inf)])
def test_a_non_finite_number_never_holds(value, reference):
    assert not Claims().close("x", value, reference, rtol=1.0, atol=1.0)


def test_bad_tolerances_and_texts_are_refused():
    c = Claims()
    with pytest.raises(ValueError, match="tolerance"):
        c.close("no tolerance", 1.0, 1.0)
    with pytest.raises(ValueError, match="rtol"):
        c.close("negative", 1.0, 1.0, rtol=-1e-3)
    with pytest.raises(ValueError, match="text"):
        c.holds("  ", True, "")
    assert len(c) == 0


def test_the_notebook_shows_the_table():
    c = Claims()
    c("a", 1, "e")            # the chapters' old claim(text, holds, evidence) call
    assert c._repr_markdown_() == c.table()
    assert "| a | holds | e |" in c.table()
    c("b", 0, "e")
    assert "| b | **fails** | e |" in c.table()


def test_numbers_are_written_without_e_notation():
    """Values, references and tolerances read as the book writes numbers (no ``1e-06``), and read back."""
    import re
    c = Claims()
    c.close("tiny", 3.91377632e-06, 0.0, atol=2e-05)
    c.close("plain", 0.1728081785, 0.1728080316, rtol=1e-6)
    tiny, plain = (x.evidence for x in c)
    assert not re.search(r"\d[eE][-+]?\d", tiny + plain), (tiny, plain)
    m = re.fullmatch(r"\$(\S+)\\times10\^\{(-?\d+)\}\$ against 0 \(tolerance \$(\S+)\\times10\^\{(-?\d+)\}\$\)", tiny)
    assert m, tiny
    assert float(m[1]) * 10.0 ** int(m[2]) == pytest.approx(3.91377632e-06, rel=1e-9)
    assert float(m[3]) * 10.0 ** int(m[4]) == pytest.approx(2e-05, rel=1e-12)
    assert plain == "0.1728081785 against 0.1728080316 (tolerance $10^{-6}$·|ref|)"
