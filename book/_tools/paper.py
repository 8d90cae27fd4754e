"""The paper's own numbering and bibliography, read from its LaTeX source.

The paper (``paper/flapping-strategies.tex``, its bibliography appended in BibTeX) is
the one source: this module computes the numbers LaTeX (class revtex4-2) gives its
equations, figures, tables and sections by walking the source in order, and extracts
the BibTeX entries.  Nothing here is typed by hand, so a chapter cites ``eq:U1FFT``-style
labels and the book prints the paper's numbers.

Numbering rules followed (those of LaTeX, amsmath and revtex4-2):

* ``equation`` gives one number, ``align``/``gather``/``eqnarray`` one per row (rows split
  at top-level ``\\\\``), unless the row says ``\\nonumber`` or ``\\notag``; starred
  environments give none;
* inside ``subequations`` the counter advances once and rows are lettered (3a), (3b);
  a label placed on the ``subequations`` itself names the parent number (3);
* after ``\\appendix`` sections are lettered A, B, ... and equations restart in each
  appendix as (A1), (A2), ...; figures and tables keep counting;
* ``\\section*`` is not numbered; ``%`` comments and ``comment`` environments are skipped.
"""

from __future__ import annotations

import functools
import os
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(os.environ.get("FLAPPING_BOOK_ROOT") or Path(__file__).resolve().parents[2])
SOURCE = "paper/flapping-strategies.tex"

MATH_ENVS = {"equation": False, "align": True, "gather": True, "eqnarray": True, "multline": False,
             "flalign": True, "alignat": True}
ROMAN = ["", "I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X", "XI", "XII"]


@dataclass(frozen=True)
class Numbering:
    """Label -> printed number, by kind (``eq``, ``fig``, ``tab``, ``sec``), in source order."""
    equations: dict
    figures: dict
    tables: dict
    sections: dict

    def number(self, label: str) -> str:
        """The number the paper prints for ``label`` (e.g. ``eq:odeU`` -> ``"4b"``)."""
        for table in (self.equations, self.figures, self.tables, self.sections):
            if label in table:
                return table[label]
        raise KeyError(f"label {label!r} is not defined in the paper ({SOURCE})")

    def cite(self, label: str) -> str:
        """How the paper would cite ``label``: ``eq. (4b)``, ``Fig. 5``, ``Table I``, ``Sec. III``."""
        n = self.number(label)
        if label in self.equations:
            return f"eq. ({n})"
        if label in self.figures:
            return f"Fig. {n}"
        if label in self.tables:
            return f"Table {n}"
        return f"Appendix {n}" if n[:1].isalpha() and not n[:1] in "IVX" else f"Sec. {n}"


def source(root: Path = ROOT) -> str:
    return (Path(root) / SOURCE).read_text()


def _strip(tex: str) -> str:
    """Drop comments (``%`` to end of line, unless escaped) and ``comment`` environments."""
    tex = re.sub(r"\\begin\{comment\}.*?\\end\{comment\}", "", tex, flags=re.S)
    return re.sub(r"(?<!\\)%[^\n]*", "", tex)


def _body(tex: str) -> str:
    start = tex.find(r"\begin{document}")
    end = tex.find(r"\bibliography{")
    return tex[start:end if end > 0 else len(tex)]


_TOKEN = re.compile(r"\\(begin|end)\{([A-Za-z*]+)\}|\\(section|subsection|appendix)\b(\*?)|\\label\{([^}]+)\}|"
                    r"\\\\|\\nonumber\b|\\notag\b|[{}]")


def _letters(k: int) -> str:
    return chr(ord("a") + k)


def numbering(tex: str | None = None) -> Numbering:
    """Compute the paper's numbers from its source (default: the repository's copy)."""
    tex = _body(_strip(source() if tex is None else tex))
    eqs, figs, tabs, secs = {}, {}, {}, {}
    eq = fig = tab = sec = sub = 0
    appendix = False
    stack = []           # open environments
    row = None           # state of the current numbered display: dict
    sub_parent = None    # (number string, letter counter) inside subequations
    depth = 0            # brace depth inside a math row (\\ inside braces is not a row end)
    float_kind = None
    pending_sec_label = None

    def eq_str(n):
        return f"{chr(ord('A') + sec - 1)}{n}" if appendix else str(n)

    def close_row():
        nonlocal eq
        if row is None:
            return
        if row["numbered"]:
            if sub_parent is not None:
                sub_parent[1] += 1
                num = sub_parent[0] + _letters(sub_parent[1] - 1)
            else:
                eq += 1
                num = eq_str(eq)
            for lab in row["labels"]:
                eqs[lab] = num
        row["labels"] = []
        row["numbered"] = not row["star"]

    for m in _TOKEN.finditer(tex):
        tok = m.group(0)
        if m.group(1):  # begin/end
            kind, env = m.group(1), m.group(2)
            base = env.rstrip("*")
            if kind == "begin":
                stack.append(env)
                if env == "subequations":
                    eq += 1
                    sub_parent = [eq_str(eq), 0]
                    sub_parent.append(True)  # a label now names the parent
                elif base in MATH_ENVS and row is None:
                    row = {"star": env.endswith("*"), "numbered": not env.endswith("*"), "labels": [],
                           "multi": MATH_ENVS[base]}
                    depth = 0
                    if sub_parent is not None:
                        sub_parent[2] = False
                elif base in ("figure", "table", "longtable"):
                    float_kind = "figure" if base == "figure" else "table"
            else:
                if stack and stack[-1] == env:
                    stack.pop()
                if env == "subequations":
                    sub_parent = None
                elif base in MATH_ENVS and row is not None and env not in stack:
                    close_row()
                    row = None
                elif base in ("figure", "table", "longtable"):
                    float_kind = None
            continue
        if m.group(3):  # section / subsection / appendix
            if m.group(3) == "appendix":
                appendix, sec, sub = True, 0, 0
            elif m.group(4):
                continue  # starred: unnumbered
            elif m.group(3) == "section":
                sec += 1
                sub = 0
                if appendix:
                    eq = 0
                pending_sec_label = chr(ord("A") + sec - 1) if appendix else ROMAN[sec]
            else:
                sub += 1
                pending_sec_label = (chr(ord("A") + sec - 1) + f" {sub}") if appendix else \
                    f"{ROMAN[sec]} {chr(ord('A') + sub - 1)}"
            continue
        if m.group(5):  # label
            lab = m.group(5)
            if row is not None:
                row["labels"].append(lab)
            elif sub_parent is not None and sub_parent[2]:
                eqs[lab] = sub_parent[0]
            elif float_kind == "figure":
                fig += 1
                figs[lab] = str(fig)
            elif float_kind == "table":
                tab += 1
                tabs[lab] = ROMAN[tab]
            elif pending_sec_label is not None:
                secs[lab] = pending_sec_label
            continue
        if row is None:
            continue
        if tok == "{":
            depth += 1
        elif tok == "}":
            depth -= 1
        elif tok in (r"\nonumber", r"\notag"):
            row["numbered"] = False
        elif tok == "\\\\" and row["multi"] and depth == 0 and stack and stack[-1].rstrip("*") in MATH_ENVS:
            close_row()
    return Numbering(eqs, figs, tabs, secs)


@functools.lru_cache(maxsize=None)
def default_numbering() -> Numbering:
    return numbering()


def bibtex(tex: str | None = None) -> str:
    """The BibTeX entries appended to the paper's source (after ``\\bibliography{...}``)."""
    tex = source() if tex is None else tex
    start = tex.find(r"\bibliography{")
    if start < 0:
        raise ValueError(f"{SOURCE} has no \\bibliography")
    rest = tex[tex.index("\n", start) + 1:]
    end = rest.rfind(r"\end{document}")
    return rest[:end if end >= 0 else len(rest)].strip() + "\n"


def citation_keys(tex: str | None = None) -> list[str]:
    """Keys cited in the paper's text, in order of first citation."""
    tex = _body(_strip(source() if tex is None else tex))
    keys = []
    for group in re.findall(r"\\cite[tp]?\*?(?:\[[^\]]*\])?\{([^}]+)\}", tex):
        for k in group.split(","):
            k = k.strip()
            if k and k not in keys:
                keys.append(k)
    return keys


def abstract(tex: str | None = None) -> str:
    tex = source() if tex is None else tex
    m = re.search(r"\\begin\{abstract\}(.*?)\\end\{abstract\}", tex, flags=re.S)
    return " ".join(m.group(1).split()) if m else ""


PAPER_KEY = "chicovazquez_flapping_strategies"


def paper_entry(tex: str | None = None) -> str:
    """A BibTeX entry for the paper itself, from its ``\\title`` and ``\\author`` commands."""
    tex = source() if tex is None else tex
    title = re.search(r"\\title\{([^}]*)\}", tex).group(1)
    authors = re.findall(r"\\author\{([^}]*)\}", tex)

    def surname_first(name):
        parts = name.split()
        return f"{parts[-1]}, {' '.join(parts[:-1])}"
    return (f"@unpublished{{{PAPER_KEY},\n  title={{{title}}},\n  author={{{' and '.join(map(surname_first, authors))}}},\n"
            f"  note={{LaTeX source: {SOURCE} in this book's repository}},\n}}\n")


# a DOI field's value: ``{...}`` or ``"..."`` after ``doi =`` (any case, any spacing, newlines inside)
_DOI_FIELD = re.compile(r"(\bdoi\s*=\s*)(\{([^{}]*)\}|\"([^\"]*)\")", re.I)
# what may stand before the DOI itself: a resolver URL (doi.org, dx.doi.org, http or https) or "doi:"
_DOI_PREFIX = re.compile(r"^(?:https?://(?:dx\.)?doi\.org/|doi:\s*)", re.I)


def bare_doi(value: str) -> str:
    """The DOI itself (``10.1098/rstb.2005.1733``) from a DOI field that may hold a resolver URL.

    The bibliography style (pybtex, through sphinxcontrib-bibtex) prints a DOI as a link to
    ``https://doi.org/`` + the field, so a field holding ``https://doi.org/10...`` would give
    ``https://doi.org/https://doi.org/10...``; whitespace (line breaks inside the braces) goes too.
    """
    doi = "".join(value.split())
    while True:
        stripped = _DOI_PREFIX.sub("", doi)
        if stripped == doi:
            return doi
        doi = stripped


def normalize_dois(bib: str) -> str:
    """``bib`` with every DOI field reduced to the bare DOI (:func:`bare_doi`), nothing else changed."""
    def one(m):
        value = m.group(3) if m.group(3) is not None else m.group(4)
        return f"{m.group(1)}{{{bare_doi(value)}}}"
    return _DOI_FIELD.sub(one, bib)


def references_bib(tex: str | None = None) -> str:
    """The contents of ``book/references.bib``: the paper's own entry, then its bibliography
    (DOI fields as bare DOIs, :func:`normalize_dois`)."""
    return ("% Generated from " + SOURCE + " by book/_tools/paper.py (references_bib); do not edit.\n\n"
            + paper_entry(tex) + "\n" + normalize_dois(bibtex(tex)))


_KIND_WORDS = {"eq": r"(?:eqs?\.|equations?)", "fig": r"(?:figures?|figs?\.)", "sec": r"(?:sections?|secs?\.|appendix|§)",
               "tab": r"(?:tables?)"}


def cite_labels(text: str, numbering: Numbering | None = None) -> str:
    """Replace the paper's LaTeX label names in ``text`` by the numbers the paper prints.

    ``eq. (SingleFlyerFirstOrderVelocity)`` -> ``eq. (15)``, ``figure (in_phase_out_phase_comparison)``
    or ``figure U1FFT`` -> ``Fig. 10``, ``appendix AppStability`` or ``section StabilityMainText``
    -> ``Appendix E`` / ``Sec. V C``, ``(tab:ParameterValues)`` -> ``(Table I)``.  Names that
    are not labels of the paper are left alone.
    """
    n = numbering or default_numbering()
    for kind, table in (("eq", n.equations), ("fig", n.figures), ("sec", n.sections), ("tab", n.tables)):
        names = sorted((lab.split(":", 1)[1] for lab in table), key=len, reverse=True)
        if not names:
            continue
        alt = "|".join(map(re.escape, names))
        # a kind word, then the name bare or in parentheses: "eq. (odeU)", "figure U1FFT", "appendix AppStability"
        text = re.sub(rf"\b{_KIND_WORDS[kind]}\s*\(?(?:{kind}:)?({alt})\)?(?![\w])",
                      lambda m: n.cite(f"{kind}:{m.group(1)}"), text, flags=re.I)
        # a bare prefixed label anywhere: "(tab:ParameterValues)", "eq:odeU"
        text = re.sub(rf"(?<![\w:]){kind}:({alt})(?![\w])", lambda m: n.cite(f"{kind}:{m.group(1)}"), text)
    return text
