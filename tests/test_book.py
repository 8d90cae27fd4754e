"""The built book as a product: offline, with provenance, downloadable notebooks, a true index.

Uses the shared quick build (``quick_book`` in conftest.py): executed notebooks,
figure files and the HTML pages.
"""

import functools
import json
import re
import sys
from pathlib import Path
from urllib.parse import urlparse

import nbformat
import pytest
from bs4 import BeautifulSoup

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_tools"))
import figindex  # noqa: E402
from flapping_formations.plotting import figures as figures_module  # noqa: E402
from flapping_formations.errata import SEVERITIES  # noqa: E402

EXTERNAL = re.compile(r"""(?:https?:)?//[^\s"'<>)]+""")


def _is_external(url: str) -> bool:
    p = urlparse(url.strip())
    return bool(p.scheme in ("http", "https") or (not p.scheme and p.netloc)) and p.hostname not in ("127.0.0.1",
                                                                                                   "localhost")


@pytest.fixture(scope="module")
def book(quick_book):
    assert quick_book.proc.returncode == 0, quick_book.log[-4000:]
    return quick_book


@pytest.fixture(scope="module")
def toc(book):
    return figindex.toc_chapters(book.root)


def _notebook_pages(book, toc):
    return [n for n in toc if (book.site / f"{n}.ipynb").exists()]


def _soup(book, name):
    return _parsed(book.html / f"{name}.html")


def _parsed(page):
    """The parsed page, once per worker and version of the file: the tests only read the trees, and
    html.parser takes seconds for the API page (2 MB)."""
    st = page.stat()
    return _parse(page, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=None)
def _parse(page, _mtime, _size):
    return BeautifulSoup(page.read_text(), "html.parser")


def test_every_page_built(book, toc):
    for name in toc:
        assert (book.html / f"{name}.html").stat().st_size > 1000, name


def test_no_script_or_stylesheet_from_another_host(book):
    """Offline: every script, stylesheet, image, font and frame comes from the book itself."""
    bad = []
    pages = sorted(book.html.glob("*.html"))
    assert pages
    for page in pages:
        soup = _parsed(page)
        for tag, attr in (("script", "src"), ("link", "href"), ("img", "src"), ("iframe", "src"),
                          ("source", "src"), ("embed", "src"), ("object", "data")):
            for el in soup.find_all(tag):
                url = el.get(attr)
                if tag == "link" and "stylesheet" not in el.get("rel", []) and "preload" not in el.get("rel", []) \
                        and "modulepreload" not in el.get("rel", []) and "icon" not in el.get("rel", []):
                    continue
                if url and _is_external(url):
                    bad.append(f"{page.name}: <{tag} {attr}={url}>")
        for script in soup.find_all("script", src=False):  # inline scripts that would fetch code
            for url in EXTERNAL.findall(script.get_text()):
                if _is_external(url):
                    bad.append(f"{page.name}: inline script references {url}")
        for style in soup.find_all("style"):
            bad += [f"{page.name}: inline style references {u}" for u in EXTERNAL.findall(style.get_text())
                    if _is_external(u)]
    for css in book.html.joinpath("_static").rglob("*.css"):
        for m in re.finditer(r"""(?:@import\s+|url\()\s*['"]?((?:https?:)?//[^'")\s]+)""", css.read_text(errors="ignore")):
            bad.append(f"{css.relative_to(book.html)}: {m.group(1)}")
    assert not bad, "external resources:\n" + "\n".join(bad[:40])


def test_mathjax3_served_locally(book, toc):
    js = book.html / "_static" / "mathjax" / "tex-chtml.js"
    assert js.exists()
    assert re.search(r'VERSION="3\.\d+\.\d+"', js.read_text(errors="ignore")), "expected MathJax 3"
    assert any((book.html / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))
    with_math = 0
    for name in toc:
        soup = _soup(book, name)
        if not soup.select(".math, div.math, span.math"):
            continue                    # Sphinx loads MathJax only on pages that carry math
        with_math += 1
        srcs = [s.get("src", "").split("?")[0] for s in soup.find_all("script")]
        assert "_static/mathjax/tex-chtml.js" in srcs, (name, srcs)
    assert with_math >= len(toc) - 3, f"only {with_math} of {len(toc)} pages carry math"
    # only the component the pages load (and what it fetches) is shipped
    mj = book.html / "_static" / "mathjax"
    assert sorted(p.name for p in mj.glob("*.js")) == ["tex-chtml.js"]
    assert not (mj / "sre").exists() and not (mj / "output" / "svg").exists()
    assert sum(f.stat().st_size for f in mj.rglob("*") if f.is_file()) < 4e6


def test_download_button_offers_the_executed_notebook(book, toc):
    for name in _notebook_pages(book, toc):
        soup = _soup(book, name)
        links = [a.get("href") for a in soup.find_all("a") if a.get("href", "").endswith(f"{name}.ipynb")]
        assert f"_sources/{name}.ipynb" in links, (name, links)
        nb = nbformat.read(book.html / "_sources" / f"{name}.ipynb", as_version=4)
        assert nb.metadata["papermill"]["parameters"]["fidelity"] == "quick"
        assert sum(len(c.get("outputs", [])) for c in nb.cells if c.cell_type == "code") > 0, name


def test_each_chapter_says_how_to_rerun_it(book, toc):
    for name in [n for n in _notebook_pages(book, toc) if n != toc[0]]:
        soup = _soup(book, name)
        section = soup.find(id="re-running-this-chapter")
        assert section is not None, name
        code = " ".join(pre.get_text() for pre in section.find_all("pre"))
        assert f'make chapter NAME={name} PARAMS="' in code, (name, code)
        text = section.get_text(" ")
        assert "fidelity" in text and "quick" in text and ".ipynb" in text


def _saved_labels(book, name):
    return figindex.published_labels((book.root / "book" / f"{name}.md").read_text())


def test_figures_are_numbered_and_link_code_and_data(book, toc):
    """Every figure a chapter publishes is a numbered figure element ("Figure k", k = 1, 2, ... in
    reading order; "(paper Fig. N)" first when it rebuilds one of the paper's, N from the LaTeX
    source), whose caption links each function to the API page and each file to its download;
    the code that made it is on the page behind a toggle (hide-input), not removed."""
    import paper
    from docutils.nodes import make_id
    paper_numbers = {k[len("fig:"):]: v for k, v in paper.numbering().figures.items()}
    api = _soup(book, "api")
    api_ids = {t["id"] for t in api.find_all(id=True)}
    k = 0
    for name in toc:
        soup = _soup(book, name)
        for label in _saved_labels(book, name):
            k += 1
            fig = soup.find(id=make_id(label))
            assert fig is not None and fig.name == "figure", (name, label)
            cap = fig.find("figcaption")
            assert cap.find(class_="caption-number").get_text(strip=True) == f"Figure {k}", (label, k)
            text = re.sub(r"\s+", " ", cap.get_text(" "))
            if label in paper_numbers:
                assert f"(paper Fig. {paper_numbers[label]})" in text, (label, text[:120])
            funcs = [a for a in cap.find_all("a") if "api.html#" in a.get("href", "")]
            assert funcs, f"{label}: caption links no function to the API page"
            for a in funcs:
                assert a["href"].split("#", 1)[1] in api_ids, (label, a["href"])
                assert a.get_text(strip=True).startswith("flapping_formations."), (label, a.get_text())
            downloads = {a.get_text(strip=True): a["href"] for a in cap.find_all("a", class_="download")}
            assert "PNG" not in downloads and (label == "modelSchem" or {"CSV", "CSV.GZ"} & set(downloads)), \
                (label, downloads)
            for href in downloads.values():
                assert (book.html / href).exists(), (label, href)
            # the image opens full size (a phone shows it at the column's width): it links to its own file
            img = fig.find("img")
            assert img.parent.name == "a" and img.parent["href"] == img["src"], (label, img.parent)
            assert (book.html / img["src"]).exists(), (label, img["src"])
            alt = img.get("alt", "")
            assert alt.endswith(".") and len(alt.split()) >= 4 and "$" not in alt and "\\" not in alt, (label, alt)
            assert "parameters:" in text and "source revision" in text, (label, text[:200])
            cell = fig.find_parent(class_="cell")
            assert cell is not None and "tag_hide-input" in cell.get("class", []), (name, label)
            assert cell.find(class_="cell_input") is not None and "figures.publish(" in cell.get_text(), label
    assert k == len([lab for n in toc for lab in _saved_labels(book, n)]) and k > 14


def test_numbered_references_name_their_targets_number(book, toc):
    """Every {numref} link in the book reads "Figure k" (or "Table k", "Section k") with k the
    number its target carries on its own page: the figure's caption number, read from that page."""
    seen = 0
    captions = {}
    for name in toc:
        for a in _soup(book, name).select("a.reference.internal > span.std-numref"):
            link = a.parent["href"]
            page, _, anchor = link.partition("#")
            page = page or f"{name}.html"
            if page not in captions:
                target_soup = _parsed(book.html / page)
                captions[page] = {el["id"]: el.find(class_="caption-number").get_text(strip=True)
                                  for el in target_soup.find_all(["figure", "table"], id=True)
                                  if el.find(class_="caption-number")}
            shown = a.get_text(strip=True)
            if shown.startswith(("Figure", "Table")):
                assert captions[page].get(anchor) == shown, (name, link, shown, captions[page].get(anchor))
                seen += 1
    assert seen >= 20


def test_hover_previews_of_every_page(book, toc):
    """Each page's sphinx_tippy script exists and holds a preview for every numbered reference
    and every API link on the page."""
    seen = 0
    for name in list(toc) + ["index"]:
        soup = _soup(book, name)
        scripts = [s["src"] for s in soup.find_all("script", src=True) if "_static/tippy/" in s["src"]]
        assert len(scripts) == 1, (name, scripts)
        text = (book.html / scripts[0].split("?")[0]).read_text()
        assert text.startswith("selector_to_html = "), (name, text[:80])
        tips = json.loads(text[len("selector_to_html = "):text.index("\n")])
        wanted = {a["href"] for a in soup.select("a.reference.internal[href]")
                  if a.find(class_="std-numref") or a["href"].startswith("api.html#")}
        missing = sorted(h for h in wanted if f'a[href="{h}"]' not in tips)
        assert not missing, (name, missing[:5])
        seen += len(wanted)
    assert seen >= 40


def test_hover_preview_data_kept_across_builds_round_trip_and_survive_a_corrupt_file(tmp_path):
    """The preview data saved for the next (incremental) build read back equal, None keys and sets
    included; a corrupt, truncated or foreign file is ignored (no data kept, the build goes on)."""
    from types import SimpleNamespace

    import paperrefs
    js = tmp_path / "page.1234.js"
    js.write_text("selector_to_html = {}\n")
    page = {"element_id_map": {"fig-a": "fig-a"}, "refs_in_page": {(None, "fig-a"), ("api", None), ("api", "x")},
            "id_to_html": {None: "<h1>Page</h1>", "fig-a": "<figure/>"}, "custom_in_page": set(),
            "wiki_titles": set(), "dois": {"10.1/x"}, "rtd_urls": set(), "js_path": js}
    assert paperrefs._tippy_decode(json.loads(json.dumps(paperrefs._tippy_encode(page)))) == page
    app = SimpleNamespace(doctreedir=str(tmp_path), env=SimpleNamespace(found_docs={"page"}),
                          extensions={"sphinx_tippy": None},
                          builder=SimpleNamespace(format="html"))
    app.env.tippy_data = {"pages": {"page": page}, "wiki_titles": set()}
    paperrefs._tippy_save(app, None)
    app.env.tippy_data = {"pages": {}, "wiki_titles": set()}
    paperrefs._tippy_load(app, app.env, [])
    assert app.env.tippy_data["pages"] == {"page": page}
    for bad in ("{not json", "[1, 2]", '{"page": {"js_path": 3}}', "\x00\xff"):
        (tmp_path / paperrefs.TIPPY_FILE).write_text(bad, errors="surrogateescape")
        app.env.tippy_data = {"pages": {}, "wiki_titles": set()}
        paperrefs._tippy_load(app, app.env, [])
        assert app.env.tippy_data["pages"] == {}, bad


def test_site_is_light_and_holds_one_copy_of_each_file(book):
    """Issue 29, item 10: at most 25 MB, and no file (figure, data, script) stored twice under two names.
    The quick book has no PDF copies of the figures (the full book adds about 2.3 MB)."""
    import hashlib
    from collections import defaultdict
    files = [p for p in book.html.rglob("*") if p.is_file()]
    total = sum(p.stat().st_size for p in files)
    assert total <= 25e6, f"the site weighs {total / 1e6:.1f} MB"
    by_content = defaultdict(list)
    for p in files:
        if p.stat().st_size > 4096:
            by_content[hashlib.sha256(p.read_bytes()).hexdigest()].append(p.relative_to(book.html).as_posix())
    twice = [names for names in by_content.values() if len(names) > 1]
    assert not twice, twice[:5]


def test_figure_files_carry_parameters_and_revision(book, toc):
    """PNG tEXt holds label, functions, parameters, revision (the PDF Subject: see test_figures)."""
    from PIL import Image
    labels = [lab for name in toc for lab in _saved_labels(book, name)]
    assert labels
    for label in labels:
        png = book.site / "figures" / f"{label}.png"
        meta = json.loads(Image.open(png).info["Description"])
        assert meta["label"] == label and meta["functions"] and meta["revision"] not in ("", "unknown")
        assert isinstance(meta["parameters"], dict) and meta["parameters"]
        assert meta["legend_overflow_px"] < 1.0, f"{label}: a legend sticks out of its panel"
        assert meta["tick_overlap_px"] < 1.0, f"{label}: two tick labels run into each other"
        # the quick book (built here) writes no PDF copies; test_figures checks save_figure's PDFs
        assert not (book.site / "figures" / f"{label}.pdf").exists(), label
    # one copy of each published file (issue 29, item 10): the images and downloads Sphinx copies, no other
    assert not (book.html / "figures").exists()
    assert not [p for pattern in ("*.map", "*.mo", "*.po") for p in (book.html / "_static").rglob(pattern)]


def test_figure_data_saved_as_csv(book, toc):
    import csv
    missing = []
    for name in toc:
        for label in _saved_labels(book, name):
            f = book.site / "figures" / f"{label}.csv"
            gz = f.with_name(f"{label}.csv.gz")
            if label == "modelSchem":  # the schematic is drawn, not computed: no data
                continue
            if not f.exists() and not gz.exists():
                missing.append(f"{name}: {label}.csv")
                continue
            if gz.exists():   # large data ships compressed (figures.CSV_GZIP_BYTES), every value kept
                import gzip
                text = gzip.decompress(gz.read_bytes()).decode()
                assert len(text) > figures_module.CSV_GZIP_BYTES and not f.exists(), label
            else:
                text = f.read_text()
            lines = text.splitlines()
            assert lines[0].startswith("# {") and json.loads(lines[0][2:])["label"] == label
            rows = list(csv.reader(lines[1:]))
            assert len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows), label
            float(rows[1][0])
    assert not missing, "figures without data (pass data={...} to save_figure): " + ", ".join(missing)


# ---------------------------------------------------------------- the index page

def test_figure_list_matches_shared_figures_md():
    shared = [p for p in (ROOT.parent / "shared" / "FIGURES.md", Path("/work/shared/FIGURES.md")) if p.exists()]
    if not shared:
        pytest.skip("../shared/FIGURES.md is not present on this machine")
    rows = re.findall(r"^\|\s*(\d+)\s*\|\s*([A-Za-z_0-9]+)\s*\|", shared[0].read_text(), re.M)
    assert [(int(n), lab) for n, lab in rows] == [(f["number"], f["label"]) for f in figindex.paper_figures()]


@pytest.fixture(scope="module")
def index_rows(book, toc):
    soup = _soup(book, toc[0])
    rows = {}
    for tr in soup.find_all("tr"):
        cells = [td.get_text(" ", strip=True) for td in tr.find_all("td")]
        if len(cells) == 4 and re.fullmatch(r"\d+", cells[0]):
            rows[cells[1].split(":")[0].strip()] = cells
    return rows


@pytest.mark.parametrize("fig", figindex.paper_figures(), ids=lambda f: f["label"])
def test_index_maps_paper_figure_to_its_chapter(book, index_rows, fig):
    label = fig["label"]
    assert label in index_rows, f"figure {label} missing from the index page"
    row = index_rows[label]
    chapters = figindex.figure_labels(book.root).get(label, [])
    if not chapters:
        assert row[3].startswith("not yet rebuilt")
        pytest.skip(f"no chapter rebuilds figure {fig['number']} ({label}) yet")
    for ch in chapters:
        assert figindex.chapter_title(ch, book.root) in row[2], (label, row)
    assert row[3].split()[0] in ("reproduced", "corrected", "differs"), row


def test_index_maps_every_check(book, toc):
    """Every check on the errata page (rendered independently) is in the index, with chapter and status."""
    soup = _soup(book, toc[0])
    rows = {}
    for tr in soup.find_all("tr"):
        cells = [td.get_text(" ", strip=True) for td in tr.find_all("td")]
        if len(cells) == 4 and not re.fullmatch(r"\d+", cells[0]):
            rows[cells[0]] = cells
    if "errata" not in toc:
        pytest.skip("no errata page")
    errata = re.sub(r"\s+", " ", _soup(book, "errata").get_text(" "))
    n = int(re.search(r"(\d+) checks:", errata).group(1))
    assert len(rows) == n, (len(rows), n)
    for key, (_, status, chapter, where) in rows.items():
        assert key in errata, key
        assert status in SEVERITIES, (key, status)
    shown = re.findall(r"Check `([^`]+)`, shown in", "\n".join(
        c.get("text/markdown", "") for cell in nbformat.read(book.site / "errata.ipynb", as_version=4).cells
        for c in [o.get("data", {}) for o in cell.get("outputs", [])]))
    assert shown, "errata page lists no discrepancies"
    for key in shown:  # the entries of the errata page's sections
        assert rows[key][1] in SEVERITIES, rows[key]


def test_index_status_rules():
    """Status from verdicts, independently of the page: a figure named by a substantive error differs."""
    from flapping_formations.errata import Check
    agree = Check(key="x", where="eq. (1)", claim="", verdict="agrees")
    fixed = Check(key="y", where="fig. U1FFT, panel (a)", claim="", verdict="typo", corrected="$1$")
    open_ = Check(key="z", where="", claim="", verdict="substantive error", numbers={"figure": "U1velocities"})
    assert [figindex.report_status(c) for c in (agree, fixed, open_)] == ["reproduced", "corrected", "differs"]
    assert [figindex.check_status(c) for c in (agree, fixed, open_)] == ["agrees", "typo", "substantive error"]
    rows = {r["label"]: r for r in figindex.figure_rows([agree, fixed, open_])}
    if "U1FFT" in figindex.figure_labels():
        assert rows["U1FFT"]["status"] == "corrected" and rows["U1FFT"]["checks"] == ["y"]
    if "U1velocities" in figindex.figure_labels():
        assert rows["U1velocities"]["status"] == "differs"
    assert rows["modelSchem"]["checks"] == []


def test_published_labels_read_the_call_not_the_plots_own_strings():
    """A publish() call whose plot is built inline with quoted strings of its own (legend labels) is
    indexed under its label; save_figure(label=...) and a commented-out call are read right."""
    import figindex
    text = ('# T\n\n```{code-cell} ipython3\n:tags: [hide-input]\n'
            'figures.publish(p.peaks([a, b], ["passive", f"$k={k:g}$"],\n    [c]), "the_label",\n    "Caption.", functions=[f])\n'
            '# figures.publish(x, "commented")\nfigures.save_figure(fig, label="second", functions=[f])\n```\n'
            '\n```python\nfigures.publish(x, "shown_not_run")\n```\n')
    assert figindex.published_labels(text) == ["the_label", "second"]
    pos = dict((label, at) for at, label in figindex.published_figures(text))
    assert text[pos["the_label"]:].startswith("figures.publish(p.peaks") and text[pos["second"]:].startswith("figures.save")
