"""The paper's own numbering and bibliography, read from its LaTeX source (book/_tools/paper.py)."""

import re
import sys
from pathlib import Path

import pytest
import yaml

from flapping_formations.errata import prose

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_tools"))
import paper  # noqa: E402

# A small source whose numbers follow from the LaTeX rules by hand: (1); align rows (2), -, (3);
# subequations (4) with rows (4a), (4b); a starred display; a figure; appendix A with (A1), (A2a).
SAMPLE = r"""
\begin{document}
\section{One}\label{sec:one}
\begin{equation}\label{eq:a} x \end{equation}
% \begin{equation}\label{eq:commented} y \end{equation}
\begin{align}
 a &= b \label{eq:b}\\
 c &= \begin{cases} 1 \\ 2 \end{cases} \nonumber\\
 e &= f \label{eq:c}
\end{align}
\begin{subequations}\label{eq:sub}
\begin{align}
 g &= h, \label{eq:suba}\\
 i &= j \label{eq:subb}
\end{align}
\end{subequations}
\begin{align*} k \end{align*}
\begin{figure}\caption{c}\label{fig:one}\end{figure}
\subsection{Two}\label{sec:two}
\begin{comment}\begin{equation}\label{eq:hidden}\end{equation}\end{comment}
\appendix
\section{App}\label{sec:app}
\begin{equation}\label{eq:app} z \end{equation}
\begin{subequations}\begin{align} p \label{eq:appsub} \end{align}\end{subequations}
\begin{figure}\label{fig:two}\end{figure}
\bibliography{x}
@article{k1, title={T}}
\end{document}
"""


def test_numbering_follows_the_latex_rules():
    n = paper.numbering(SAMPLE)
    assert n.equations == {"eq:a": "1", "eq:b": "2", "eq:c": "3", "eq:sub": "4", "eq:suba": "4a", "eq:subb": "4b",
                           "eq:app": "A1", "eq:appsub": "A2a"}
    assert n.figures == {"fig:one": "1", "fig:two": "2"}
    assert n.sections == {"sec:one": "I", "sec:two": "I A", "sec:app": "A"}
    assert n.cite("eq:suba") == "eq. (4a)" and n.cite("fig:two") == "Fig. 2" and n.cite("sec:app") == "Appendix A"
    with pytest.raises(KeyError, match="eq:hidden"):
        n.number("eq:hidden")
    assert paper.bibtex(SAMPLE).strip() == "@article{k1, title={T}}"


def test_paper_figure_list_is_the_source_order():
    """book/_tools/paper_figures.yml (the index's list) numbers each figure as the LaTeX source does."""
    listed = {f["label"]: str(f["number"]) for f in yaml.safe_load((ROOT / "book/_tools/paper_figures.yml").read_text())}
    computed = {k[len("fig:"):]: v for k, v in paper.numbering().figures.items()}
    assert listed == computed


def test_every_equation_label_of_the_paper_is_numbered():
    tex = paper._body(paper._strip(paper.source()))
    labels = set(re.findall(r"\\label\{(eq:[^}]+)\}", tex))
    assert labels == set(paper.numbering().equations)


def test_references_bib_is_the_papers_bibliography():
    assert (ROOT / "book" / "references.bib").read_text() == paper.references_bib()
    from pybtex.database import parse_string
    entries = parse_string(paper.references_bib(), "bibtex").entries
    assert set(paper.citation_keys()) <= set(entries)
    assert paper.PAPER_KEY in entries and len(entries) > 40


def test_api_page_documents_every_public_module():
    import pkgutil

    import flapping_formations as ff
    api = (ROOT / "book" / "api.md").read_text()
    listed = set(re.findall(r"automodule:: (\S+)", api))
    public = {m.name for m in pkgutil.walk_packages(ff.__path__, ff.__name__ + ".")
              if not any(p.startswith("_") for p in m.name.split("."))
              and not (m.name.startswith(ff.__name__ + ".errata.") and m.name.rsplit(".", 1)[1] != "registry")}
    assert public <= listed, sorted(public - listed)


def test_label_names_in_prose_become_the_papers_numbers():
    n = paper.numbering(SAMPLE)
    assert paper.cite_labels("eq. (suba) and figure (two)", n) == "eq. (4a) and Fig. 2"
    assert paper.cite_labels("appendix app, section one", n) == "Appendix A, Sec. I"
    assert paper.cite_labels("see eq:b; the a priori estimate", n) == "see eq. (2); the a priori estimate"
    assert paper.cite_labels("section 4.1, equation (unknown)", n) == "section 4.1, equation (unknown)"
    real = paper.default_numbering()
    assert paper.cite_labels("eq. (SingleFlyerFirstOrderVelocity)") == f"eq. ({real.equations['eq:SingleFlyerFirstOrderVelocity']})"


@pytest.mark.parametrize("text, tex", [
    ("At d* = 0.3 the", "At $d^*$ = 0.3 the"),                       # the star of d* survives
    ("cos(4*pi*d*) here", r"$\cos(4\,\pi \,d^*)$ here"),               # the closing parenthesis too
    ("gaps d*(chi) and 2.5e-07", r"gaps $d^*(\chi )$ and $2.5\times10^{-7}$"),
    ("x*(y+1)", r"$x\,(y+1)$"),                                        # a product stays a product
    ("a long $" + "x+" * 40 + "y$ formula", None),                     # too long to stay inline
])
def test_plain_typesets_ascii_mathematics(text, tex):
    """errata.prose.plain: ASCII mathematics of the errata evidence as TeX; MathJax (and LaTeX) parse
    each span, so every span must be balanced, and a long formula becomes a display."""
    out = prose.plain(text)
    if tex is None:
        assert "\n\n$$" in out and out.count("$$") == 2
    else:
        assert out == tex
    for span in re.findall(r"\$([^$]+)\$", out):
        assert span.count("(") == span.count(")") and span.count("{") == span.count("}")
        assert not re.search(r"\^\\,", span)


def test_prose_math_keeps_a_long_formula_a_display():
    r"""A long formula of a \text{...} statement becomes a display: its blank lines survive."""
    out = prose.prose_math("+".join(f"x_{{{i}}}" for i in range(1, 25)) + "=0"
                              r"\text{ for all }t")
    assert out.startswith("\n\n$$") and out.count("$$") == 2 and "$$\n\n for all $t$" in out
    assert prose.prose_math(r"a<b\text{ for }d>0") == "$a<b$ for $d>0$"


@pytest.mark.parametrize("field", ["10.1098/rstb.2005.1733", "https://doi.org/10.1098/rstb.2005.1733",
                                   "\nhttps://doi.org/10.1098/rstb.2005.1733", "http://dx.doi.org/10.1098/rstb.2005.1733",
                                   "doi:10.1098/rstb.2005.1733", "HTTPS://DOI.ORG/https://doi.org/10.1098/rstb.2005.1733"])
def test_a_doi_field_gives_one_resolver_prefix(field):
    """A DOI field holding a bare DOI or a resolver URL (the paper's bibliography has both) is
    rendered by the book's bibliography style (pybtex unsrt, as sphinxcontrib-bibtex uses it)
    as a link with exactly one https://doi.org/."""
    bib = "@article{k, title={T}, author={A, B}, journal={J}, year={2020},\n  doi={" + field + "}}\n"
    links = _rendered_doi_links(paper.normalize_dois(bib))
    assert links == ["https://doi.org/10.1098/rstb.2005.1733"]
    assert paper.bare_doi(field) == "10.1098/rstb.2005.1733"


def _rendered_doi_links(bib: str) -> list[str]:
    from pybtex.database import parse_string
    from pybtex.plugin import find_plugin
    data = parse_string(bib, "bibtex")
    style = find_plugin("pybtex.style.formatting", "unsrt")()
    html = find_plugin("pybtex.backends", "html")()
    out = [e.text.render(html) for e in style.format_entries(data.entries.values())]
    return [u for text in out for u in re.findall(r'href="([^"]*doi\.org[^"]*)"', text)]


def test_references_have_no_doubled_doi_prefix():
    """Every DOI of book/references.bib is bare, and every rendered DOI link has one prefix."""
    from pybtex.database import parse_string
    entries = parse_string(paper.references_bib(), "bibtex").entries
    dois = {k: e.fields["doi"] for k, e in entries.items() if "doi" in e.fields}
    assert len(dois) >= 5
    assert not {k: d for k, d in dois.items() if not re.fullmatch(r"10\.\d{4,9}/\S+", d)}
    links = _rendered_doi_links(paper.references_bib())
    assert len(links) == len(dois)
    assert not [u for u in links if u.count("doi.org/") != 1 or not u.startswith("https://doi.org/10.")]
