"""Numbered tables (plotting.tables): a MyST table directive with a name and a caption."""

import pytest

from flapping_formations.plotting.tables import table

ROWS = ["| a | b |", "|---|---|", "| 1 | 2 |"]


def test_table_is_a_named_directive_with_its_rows():
    t = table(ROWS, name="tab-x", caption="Two  numbers\n in a row.")
    md = t._repr_markdown_()
    assert md.startswith("::::{table} Two numbers in a row.\n:name: tab-x\n")
    assert all(r in md for r in ROWS) and md.rstrip().endswith("::::")
    assert table("\n".join(ROWS), name="tab-x", caption="c").rows == ROWS


@pytest.mark.parametrize("kw, match", [
    (dict(rows=["| a |"]), "rows must be the lines of a Markdown table"),
    (dict(rows=["a", "b"]), "rows must be the lines of a Markdown table"),
    (dict(name="Tab_X"), "name must be lower case"),
    (dict(name=""), "name must be lower case"),
    (dict(caption="  "), "caption must be a non-empty sentence"),
])
def test_bad_tables_are_refused(kw, match):
    args = dict(rows=ROWS, name="tab-x", caption="c") | kw
    with pytest.raises(ValueError, match=match):
        table(args.pop("rows"), **args)
