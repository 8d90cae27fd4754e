"""Sphinx extension: the PDF (LaTeX builder) shows what the HTML shows, numbered as the HTML is.

* Chapters carry the HTML's numbers (``env.toc_secnumbers``, from ``_toc.yml``'s ``numbered`` parts):
  the landing page's sections and the unnumbered parts' pages are unnumbered chapters, and each
  part of ``_toc.yml`` starts with an (unnumbered) ``\\part`` page with its caption.
* Code the HTML folds away (``hide-input``, ``hide-output``, ``hide-cell``) is not printed.
* A section left empty by HTML-only content (the figure gallery) is dropped.
* The bibliography stays in the page that holds the ``bibliography`` directive (Sphinx would move
  it to the end of the book).
* Tables wrap their cells within the text width: columns get widths from their text.
* ``<br>`` in Markdown (a table cell's line break) is a line break.
"""

from __future__ import annotations

import re

from docutils import nodes
from sphinx import addnodes
from sphinx.builders.latex.nodes import thebibliography
from sphinx.transforms.post_transforms import SphinxPostTransform
from sphinx.util.texescape import escape

SECNUMDEPTH = 2   # LaTeX's default for chapters' sections and subsections (report class)


def _raw(tex: str) -> nodes.raw:
    return nodes.raw("", tex + "\n", format="latex")


def chapter_numbering(site_map, secnumbers: dict) -> dict:
    """For each chapter of the book: the LaTeX to put before it, ``(part caption or None, HTML number or None)``."""
    out = {}
    for tree in site_map[site_map.root.docname].subtrees:
        for k, doc in enumerate(tree.files()):
            number = secnumbers.get(doc, {}).get("")
            out[doc] = (tree.caption if k == 0 else None, number[0] if number else None)
    return out


def latex_before(part, number) -> str:
    tex = rf"\setcounter{{secnumdepth}}{{-2}}\part{{{escape(part)}}}" if part else ""
    if number is None:
        return tex + r"\setcounter{secnumdepth}{-1}"
    return tex + rf"\setcounter{{secnumdepth}}{{{SECNUMDEPTH}}}\setcounter{{chapter}}{{{number - 1}}}"


def _hidden(cell) -> set:
    mode = cell.get("hide_mode") or ""
    return {"all": {"cell_code_source", "cell_code_output"}, "input": {"cell_code_source"},
            "output": {"cell_code_output"}, "input+output": {"cell_code_source", "cell_code_output"}}.get(mode, set())


def _empty(section) -> bool:
    body = section.children[1:]
    return not any(n.astext().strip() for n in body) and not any(
        isinstance(x, (nodes.image, nodes.math_block, nodes.table)) for n in body for x in n.findall())


COLUMN_PAD = 4     # characters: the two \tabcolsep (6 pt each) of a column, in small type
LINE_CHARS = 110   # characters of small type in the text width (6.5 in)
SHORT = 16         # characters: a cell this short is not broken ("paper Fig. 12", "reproduced")


def column_widths(rows: list[list[str]], cap: int = 60, line: int = LINE_CHARS) -> list[int]:
    """Column widths in tenths of a character, for Sphinx's ``\\X{w}{total}`` columns (each spends
    two ``\\tabcolsep``, ``COLUMN_PAD``, of its share on padding).  No column is narrower than its
    longest word (a line may break after a hyphen) or its longest cell of at most ``SHORT`` characters; what the line has left goes to
    the columns by their longest text (at most ``cap``)."""
    ncol = max(len(r) for r in rows)
    cols = [[" ".join(r[j].split()) for r in rows if j < len(r)] for j in range(ncol)]
    floor = [COLUMN_PAD + min(cap, 1 + max([len(t) if len(t) <= SHORT else max(map(len, re.split(r"\s+|(?<=-)", t)))
                                            for t in c if t] + [1])) for c in cols]
    want = [max(f, COLUMN_PAD + min(cap, max(map(len, c)))) for f, c in zip(floor, cols)]
    spare, extra = line - sum(floor), sum(want) - sum(floor)
    if sum(want) <= line or spare <= 0 or extra == 0:
        return [10 * w for w in (want if sum(want) <= line else floor)]
    return [round(10 * (f + spare * (w - f) / extra)) for f, w in zip(floor, want)]


def math_text(source: str) -> str:
    """About as many characters as TeX source of inline maths prints (a command one, braces and
    scripts none), with a space after each relation, operator or comma where TeX may break the line."""
    return re.sub(r"([=<>+,])", r"\1 ", re.sub(r"[{}^_]", "", re.sub(r"\\[A-Za-z]+\s*", "x", source)))


def cell_text(entry) -> str:
    """A cell's text as long as it prints: maths by ``math_text``, code 1.4 times (monospace is wider)."""
    return "".join(math_text(str(t)) if isinstance(t.parent, nodes.math) else
                   str(t) + "x" * (len(t) * 2 // 5) if isinstance(t.parent, nodes.literal) else str(t)
                   for t in entry.findall(nodes.Text) if not isinstance(t.parent, nodes.raw))   # raw HTML prints nothing


DOTTED = re.compile(r"\b[A-Za-z_]\w*(?:\.[A-Za-z_]\w*){2,}")   # a.b.c: a module path in prose or a type


def break_dotted_names(document) -> None:
    """A long dotted name outside code may break after its dots (``\\allowbreak``), as code does."""
    for t in list(document.findall(nodes.Text)):
        if isinstance(t.parent, (nodes.FixedTextElement, nodes.literal, nodes.math, nodes.raw, nodes.title)) or not DOTTED.search(t):
            continue
        parts = re.split(r"(?<=\w\.)(?=[A-Za-z_])", str(t))
        new = [nodes.Text(parts[0])]
        for p in parts[1:]:
            new += [nodes.raw("", r"\allowbreak{}", format="latex"), nodes.Text(p)]
        t.parent.replace(t, new)


class PdfAsHtml(SphinxPostTransform):
    default_priority = 760      # after Sphinx's BibliographyTransform (750) and the only-directive filter
    formats = ("latex",)

    def run(self, **kwargs):
        for cell in list(self.document.findall(nodes.container)):
            drop = _hidden(cell)
            for child in list(cell.children):
                if child.get("nb_element") in drop:
                    cell.remove(child)
        for raw in self.document.findall(nodes.raw):
            if "html" in raw.get("format", "").split() and raw.astext().strip().lower() in ("<br>", "<br/>", "<br />"):
                raw.replace_self(_raw(r"\newline{}"))
        self._bibliography()
        for section in list(self.document.findall(nodes.section)):
            if section.parent is not None and _empty(section):
                section.parent.remove(section)
        self._tables()
        break_dotted_names(self.document)
        site_map = getattr(self.env, "external_site_map", None)
        if site_map is None or self.env.docname != site_map.root.docname:
            return
        before = chapter_numbering(site_map, self.env.toc_secnumbers)
        root = next(self.document.findall(nodes.section), None)
        if root is not None:     # the landing page's own sections: unnumbered chapters
            root.insert(1, _raw(r"\setcounter{secnumdepth}{-1}"))
        for sof in list(self.document.findall(addnodes.start_of_file)):
            if sof["docname"] in before:
                sof.parent.insert(sof.parent.index(sof), _raw(latex_before(*before[sof["docname"]])))

    def _tables(self):
        for table in self.document.findall(nodes.table):
            if "colwidths-given" in table["classes"]:
                continue
            for group in table.findall(nodes.tgroup):
                rows = [[cell_text(e) for e in row.findall(nodes.entry)] for row in group.findall(nodes.row)]
                specs = [c for c in group.children if isinstance(c, nodes.colspec)]
                if not rows or len(specs) != max(len(r) for r in rows):
                    break
                for spec, width in zip(specs, column_widths(rows)):
                    spec["colwidth"] = width
            else:
                table["classes"].append("colwidths-given")

    def _bibliography(self):
        """Back into the page whose ``bibliography`` directive made the citations (their ``docname``)."""
        bib = next(self.document.findall(thebibliography), None)
        page = bib[0].get("docname") if bib is not None and len(bib) else None
        home = next((s for s in self.document.findall(addnodes.start_of_file) if s["docname"] == page), None)
        if home is not None:
            bib.parent.remove(bib)
            next(home.findall(nodes.section), home).append(bib)


def setup(app):
    app.add_post_transform(PdfAsHtml)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}


def overfull_boxes(log: str, limit: float = 5.0) -> list[tuple[float, str]]:
    """The overfull ``\\hbox`` es of a LaTeX log wider than ``limit`` pt: (excess in pt, where)."""
    found = re.findall(r"Overfull \\hbox \(([\d.]+)pt too wide\) (.*)", log)
    return [(float(pt), where.strip()) for pt, where in found if float(pt) > limit]
