"""Sphinx extension: cite the paper's equations, figures and sections by the paper's numbers.

* Role ``{paper}`eq:odeU``` prints "paper eq. (7b)"; ``{paper}`fig:U1FFT``` prints
  "paper Fig. 10" and links to the book's figure that rebuilds it (figure named
  ``U1FFT``); ``{paper}`sec:inphase``` prints "paper Sec. V A".  The numbers come from
  the LaTeX source (``paper.py``), so a label the paper does not define fails the build.
* Every figure of the book whose name is a paper figure's label gets "(paper Fig. N)"
  at the start of its caption.
* Directive ``execution-report``: the tables of the build's execution record (``_execution.json``,
  written by ``build.py``; the page that uses it is rebuilt on every build).
* Hover previews across incremental builds: sphinx_tippy keeps the preview data of the pages
  written in this build only, so the links of a page written again to the pages that were not
  would have no preview; the data of every page are kept beside the environment
  (``tippy-pages.json``, checked with the doctrees by ``build.py``) and read back.
"""

from __future__ import annotations

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.addnodes import pending_xref
from sphinx.transforms import SphinxTransform
from sphinx.util import logging

import paper

logger = logging.getLogger(__name__)


def paper_role(name, rawtext, text, lineno, inliner, options=None, content=None):
    label = text.strip()
    numbering = paper.default_numbering()
    try:
        cite = numbering.cite(label)
    except KeyError as exc:
        msg = inliner.reporter.error(str(exc), line=lineno)
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    shown = nodes.Text(f"paper {cite}")
    if label.startswith("fig:"):
        ref = pending_xref("", refdomain="std", reftype="ref", reftarget=label[4:].lower(), refexplicit=True,
                           refwarn=True)
        ref += nodes.inline("", "", shown)
        return [ref], []
    return [nodes.inline("", "", shown, classes=["paper-ref"])], []


class PaperFigureCaptions(SphinxTransform):
    """Prefix "(paper Fig. N)" to the caption of each figure that rebuilds one of the paper's."""
    default_priority = 500

    def apply(self):
        figs = paper.default_numbering().figures
        for fig in self.document.findall(nodes.figure):
            names = {n.lower() for n in fig.get("names", [])}
            hit = next((lab for lab in figs if lab[4:].lower() in names), None)
            if hit is None:
                continue
            for cap in fig.findall(nodes.caption):
                if not cap.get("paper_prefixed"):
                    cap.insert(0, nodes.inline("", f"(paper Fig. {figs[hit]}) ", classes=["paper-fig"]))
                    cap["paper_prefixed"] = True
                break


def _table(rows, header=True):
    table = nodes.table()
    group = nodes.tgroup(cols=len(rows[0]))
    table += group
    group.extend(nodes.colspec(colwidth=1) for _ in rows[0])
    parts = [(nodes.thead(), rows[:1]), (nodes.tbody(), rows[1:])] if header else [(nodes.tbody(), rows)]
    for part, part_rows in parts:
        for r in part_rows:
            row = nodes.row()
            for cell in r:
                entry = nodes.entry()
                entry += nodes.paragraph(text=cell)
                row += entry
            part += row
        group += part
    return table


class ExecutionReport(Directive):
    """The build's execution record as two tables (chapters; environment)."""

    def run(self):
        import json
        from pathlib import Path
        env = self.state.document.settings.env
        path = Path(env.srcdir) / "_execution.json"
        if not path.exists():
            return [nodes.paragraph(text="This build recorded no execution (the notebooks were built elsewhere).")]
        env.note_dependency(str(path))
        d = json.loads(path.read_text())
        rows = [["chapter", "status", "run time (s)", "from the cache"]] + [
            [r["chapter"], r["status"], "—" if r["seconds"] is None else f"{r['seconds']:.1f}", "yes" if r["cached"] else "no"]
            for r in d["rows"]]
        about = [["fidelity", d["fidelity"]], ["Python", d["python"]], ["platform", d["platform"]],
                 ["CPU count", str(d["cpu_count"])], ["chapters run at once", str(d["jobs"])],
                 ["execution wall time (s)", f"{d['execution_seconds']:.1f}"],
                 ["environment.lock SHA-256 (first 16 hex digits)", d["lock_sha256"][:16]],
                 ["source revision", d["revision"]], ["built", d["date"]]]
        return [_table(rows), _table(about, header=False)]


def number_display_math(app, doctree):
    """Give every display equation a number (MyST numbers only labelled ``$$ ... $$ (label)``):
    unlabelled ones get the label ``<page>-eq-<k>``, so the book numbers its equations in order."""
    env = app.env
    domain = env.get_domain("math")
    k = 0
    for node in doctree.findall(nodes.math_block):
        if node.get("label") or node.get("nowrap") and "amsmath" not in node.get("classes", []):
            continue
        k += 1
        label = f"{env.docname}-eq-{k}"
        domain.note_equation(env.docname, label, location=node)
        node["label"] = label
        node["number"] = domain.get_equation_number_for(label)
        node["docname"] = env.docname
        node["ids"].append(nodes.make_id(f"equation-{label}"))


THUMB_WIDTH = 360  # pixels: a gallery card is at most ~200 CSS px wide, so sharp on 2x screens


def make_thumbnails(app):
    """``figures/thumbs/<label>.png`` (``THUMB_WIDTH`` px wide) from each saved figure, for the gallery."""
    from pathlib import Path

    from PIL import Image
    src = Path(app.srcdir) / "figures"
    if not src.is_dir():
        return
    out = src / "thumbs"
    out.mkdir(exist_ok=True)
    for png in src.glob("*.png"):
        thumb = out / png.name
        if thumb.exists() and thumb.stat().st_mtime >= png.stat().st_mtime:
            continue
        with Image.open(png) as im:
            im = im.convert("RGB")
            im.thumbnail((THUMB_WIDTH, THUMB_WIDTH * 4))
            # a 256-colour palette: a card to recognise the figure by, at about half the bytes
            im.quantize(colors=256, method=Image.Quantize.MAXCOVERAGE).save(thumb, compress_level=9)


def _always_rebuild(app, env, added, changed, removed):
    return [d for d in env.found_docs if d == "execution"]


def _package_object(target: str):
    """The package object a dotted name reaches from ``flapping_formations`` (re-exports included), or None."""
    import importlib
    parts = target.split(".")
    if parts[0] != "flapping_formations":
        return None
    obj = importlib.import_module("flapping_formations")
    for part in parts[1:]:
        try:
            obj = getattr(obj, part)
        except AttributeError:
            try:
                obj = importlib.import_module(f"{obj.__name__}.{part}")
            except (ImportError, AttributeError):
                return None
    return obj


def resolve_reexports(app, env, node, contnode):
    """Python references to re-exported names (``flapping_formations.solve_leader``) or to names relative
    to the package (``Leader.earlier_time`` in another module's docstring) resolve to where the API
    reference documents the object (its defining module).  Anything else stays unresolved."""
    if node.get("refdomain") != "py":
        return None
    from flapping_formations.plotting.figures import documented_name
    target = node["reftarget"]
    mod = node.get("py:module") or ""
    for cand in (target, f"flapping_formations.{target}", f"{mod}.{target}"):
        obj = _package_object(cand)
        if obj is None:
            continue
        try:
            real = documented_name(obj)
        except AttributeError:
            continue
        if real == target:
            continue
        domain = env.get_domain("py")
        new = node.deepcopy()
        new["reftarget"] = real
        for typ in (node["reftype"], "obj"):
            found = domain.resolve_xref(env, node["refdoc"], app.builder, typ, real, new, contnode)
            if found is not None:
                return found
    return None


# MathJax 3 as sphinx-mathjax-offline copies it (24 MB) holds every combined component; the pages
# load tex-chtml.js, which fetches only TeX extensions (autoload), the CHTML fonts and, from its
# menu, the accessibility and menu modules.  Everything else is removed from the built site.
MATHJAX_KEEP = ("tex-chtml.js", "input/tex/", "output/chtml/fonts/", "a11y/", "ui/")


def prune_mathjax(app, exc):
    from pathlib import Path
    if exc is not None or app.builder.format != "html":
        return
    root = Path(app.outdir) / "_static" / "mathjax"
    if not root.is_dir():
        return
    for f in sorted(root.rglob("*"), reverse=True):
        rel = f.relative_to(root).as_posix()
        if f.is_file() and not rel.startswith(MATHJAX_KEEP):
            f.unlink()
        elif f.is_dir() and not any(f.iterdir()):
            f.rmdir()


TIPPY_FILE = "tippy-pages.json"
_SETS = ("refs_in_page", "custom_in_page", "wiki_titles", "dois", "rtd_urls")


def _tippy_encode(page: dict) -> dict:
    out = {k: sorted(page[k], key=lambda r: tuple((x is not None, x or "") for x in r)) if k == "refs_in_page"
           else sorted(page[k]) for k in _SETS}   # None in a reference: this page
    return {**out, "element_id_map": page["element_id_map"], "id_to_html": list(page["id_to_html"].items()),
            "js_path": str(page["js_path"])}


def _tippy_decode(page: dict) -> dict:
    from pathlib import Path
    out = {k: {tuple(r) for r in page[k]} if k == "refs_in_page" else set(page[k]) for k in _SETS}
    return {**out, "element_id_map": dict(page["element_id_map"]), "id_to_html": dict(page["id_to_html"]),
            "js_path": Path(page["js_path"])}


def _tippy_pages(app):
    if "sphinx_tippy" in app.extensions and getattr(app.builder, "format", "") == "html":
        from sphinx_tippy import get_tippy_data
        return get_tippy_data(app)["pages"]
    return None


def _tippy_load(app, env, docnames):
    """Before reading: the previews of the last build's pages still in the book (none if the file is bad)."""
    import json
    from pathlib import Path
    pages = _tippy_pages(app)
    try:
        kept = {name: _tippy_decode(page) for name, page in
                json.loads((Path(app.doctreedir) / TIPPY_FILE).read_text()).items()} if pages is not None else {}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return
    for name, page in kept.items():
        if name not in pages and name in env.found_docs and page["js_path"].exists():
            pages[name] = page


def _tippy_save(app, exception):
    import json
    from pathlib import Path
    pages = _tippy_pages(app)
    if exception is None and pages is not None:
        target = Path(app.doctreedir) / TIPPY_FILE
        data = {name: _tippy_encode(page) for name, page in pages.items() if name in app.env.found_docs}
        target.with_suffix(".tmp").write_text(json.dumps(data, sort_keys=True))
        target.with_suffix(".tmp").replace(target)


def setup(app):
    app.connect("env-before-read-docs", _tippy_load)
    app.connect("build-finished", _tippy_save, priority=900)   # after sphinx_tippy has written the scripts
    app.connect("build-finished", prune_mathjax)
    app.connect("missing-reference", resolve_reexports)
    app.add_role("paper", paper_role)
    app.add_transform(PaperFigureCaptions)
    app.add_directive("execution-report", ExecutionReport)
    app.connect("env-get-outdated", _always_rebuild)
    app.connect("builder-inited", make_thumbnails)
    app.connect("doctree-read", number_display_math)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
