"""Numbered tables for the book: a Markdown table inside a MyST ``{table}`` directive with a name and caption.

A chapter refers to the table by number (``{numref}`tab-energy```) instead of "the table below".  In the
book (myst-nb renders Markdown output as MyST) the directive numbers it; in Jupyter the same object shows
the caption and the plain Markdown table.
"""

from __future__ import annotations

import re

__all__ = ["NumberedTable", "table"]

_NAME = re.compile(r"[a-z][a-z0-9-]*")


class NumberedTable:
    """What :func:`table` returns: shown as a numbered MyST table in the book."""

    def __init__(self, rows, name: str, caption: str):
        self.rows, self.name, self.caption = list(rows), name, " ".join(caption.split())

    def markdown(self) -> str:
        """The ``{table}`` directive with its name, caption and the Markdown rows."""
        body = "\n".join(self.rows)
        return f"::::{{table}} {self.caption}\n:name: {self.name}\n:align: center\n\n{body}\n::::\n"

    def _repr_markdown_(self) -> str:
        return self.markdown()

    def __repr__(self):
        return f"NumberedTable({self.name!r}, {len(self.rows)} rows)"


def table(rows, *, name: str, caption: str) -> NumberedTable:
    """A numbered table from the lines of a Markdown table (header, rule, rows).

    Parameters
    ----------
    rows : sequence of str or str
        The table's Markdown lines (a string is split at line breaks).
    name : str
        The reference name, lower case with hyphens (``tab-energy``); cited as ``{numref}`name```.
    caption : str
        One sentence (MyST Markdown) saying what the table holds.
    """
    if isinstance(rows, str):
        rows = rows.splitlines()
    rows = [r for r in rows if r.strip()]
    if len(rows) < 2 or not all(r.lstrip().startswith("|") for r in rows):
        raise ValueError(f"rows must be the lines of a Markdown table (header and rule at least); got {rows[:2]!r}")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"name must be lower case letters, digits and hyphens, starting with a letter; got {name!r}")
    if not isinstance(caption, str) or not caption.strip():
        raise ValueError(f"caption must be a non-empty sentence; got {caption!r}")
    return NumberedTable(rows, name, caption)
