"""Sphinx extension: read the book's pages, and write them as HTML, in parallel processes.

Sphinx can do both in forked processes (``sphinx-build -j N``), but for this book it would
not, or not correctly:

* Jupyter Book's command line has no option for the number of processes; this extension
  sets it (``FLAPPING_BOOK_SPHINX_JOBS``, default :data:`DEFAULT_JOBS`, at most the number of
  cores + 1; 1 turns all of this off).
* Two extensions do not declare whether they are safe for parallel reading, so Sphinx reads
  serially.  Both are (source read for the pinned versions, :data:`READ_SAFE`):
  ``sphinx_multitoc_numbering`` replaces the section numbering, which runs in the main
  process after reading, and ``sphinx-mathjax-offline`` only copies files when the build has
  finished.
* ``sphinx_tippy`` (hover previews) collects each page's data while the page is written and
  writes every page's script when the build has finished.  In a forked writer those data
  stay in the child: the previews would silently be empty.  Each writer here sends them back.
* The same previews were lost by incremental builds (serial ones too): sphinx_tippy knows only
  the pages written in the current build, so a page written again had no preview of its links
  to the pages that were not.  The data of every page are kept in ``tippy-pages.json`` beside
  Sphinx's environment and read back (:func:`_tippy_load`).
* Sphinx cuts the pages into chunks in alphabetical order.  The API page (autodoc of every
  module) costs about as much to read as all the chapters together and comes first, so it
  shares its chunk with six chapters and the others wait for it.  Here the chunks are
  balanced by source size, the API page alone in one.

The methods replaced are Sphinx 7.4's ``Builder._read_parallel`` and ``_write_parallel``
(the same steps, other chunks); for another Sphinx version the extension leaves Sphinx's
own in place.  ``tests/test_book.py`` checks that the built pages carry the hover previews.
"""

from __future__ import annotations

import os
import pickle
import types

import sphinx
from sphinx.util import logging
from sphinx.util.build_phase import BuildPhase
from sphinx.util.parallel import ParallelTasks, parallel_available

logger = logging.getLogger(__name__)

ENV = "FLAPPING_BOOK_SPHINX_JOBS"
DEFAULT_JOBS = 3          # the main process resolves references while two others write
READ_SAFE = ("sphinx_multitoc_numbering", "sphinx-mathjax-offline")
VERIFIED_SPHINX = (7, 4)  # the version whose _read_parallel/_write_parallel these replace


def jobs() -> int:
    """Processes for reading and writing: ``$FLAPPING_BOOK_SPHINX_JOBS`` or :data:`DEFAULT_JOBS`."""
    raw = os.environ.get(ENV, "").strip()
    if not raw:
        return min(DEFAULT_JOBS, (os.cpu_count() or 1) + 1)
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{ENV} must be a whole number >= 1 (1: read and write in one process); got {raw!r}")
    return n


def _size(env, docname: str) -> int:
    try:
        return os.path.getsize(env.doc2path(docname))
    except OSError:
        return 0


def balanced_chunks(sizes: dict, n: int) -> list[list[str]]:
    """``n`` lists of names, greedily balanced by size (largest first into the lightest list);
    heaviest list first, empty lists dropped, names within a list in input order."""
    bins = [[] for _ in range(max(1, n))]
    load = [0] * len(bins)
    for name in sorted(sizes, key=lambda d: (-sizes[d], d)):
        i = load.index(min(load))
        bins[i].append(name)
        load[i] += sizes[name]
    order = {d: k for k, d in enumerate(sizes)}
    return [sorted(b, key=order.__getitem__) for _, b in sorted(zip(load, bins), key=lambda lb: -lb[0]) if b]


def _read_parallel(self, docnames, nproc):
    """Sphinx 7.4's ``Builder._read_parallel`` with chunks balanced by source size, merged in
    the order a serial build reads the pages.

    Sphinx merges each chunk's environment as the chunk finishes, so whatever is numbered in
    merge order (the unique names of images under ``_images``, for one) depends on which
    process finished first.  Here each page is merged on its own, in sorted order, once all
    are read: the same names as a serial build, every time.  As a chunk arrives its doctrees
    are loaded (a serial read keeps them in memory for the writing; Sphinx's parallel read
    leaves the writing to unpickle them all, 2-3 s for this book, before the first writer
    can start).
    """
    from sphinx.util.display import status_iterator

    chunks = balanced_chunks({d: _size(self.env, d) for d in docnames}, nproc)
    progress = status_iterator(chunks, "reading sources... ", "purple", len(chunks), self.app.verbosity)
    for docname in docnames:            # clear all outdated docs at once
        self.events.emit("env-purge-doc", self.env, docname)
        self.env.clear_doc(docname)

    def read_process(docs):
        self.env.app = self.app
        for docname in docs:
            self.read_doc(docname, _cache=False)
        return pickle.dumps(self.env, pickle.HIGHEST_PROTOCOL)

    read_by = {}

    def received(docs, otherenv):
        env = pickle.loads(otherenv)
        read_by.update(dict.fromkeys(docs, env))
        # the doctrees, which a serial read keeps in memory for the writing: loaded now, while the
        # other chunks are still read, instead of one after the other when the writing starts
        for docname in docs:
            self.env._write_doc_doctree_cache[docname] = self.env.get_doctree(docname)
        next(progress)

    tasks = ParallelTasks(nproc)
    for chunk in chunks:
        tasks.add_task(read_process, chunk, received)
    tasks.join()
    for docname in sorted(docnames):
        self.env.merge_info_from([docname], read_by[docname], self.app)
    logger.info("")


def _write_parallel(self, docnames, nproc):
    """Sphinx 7.4's ``Builder._write_parallel`` with balanced chunks and the hover previews kept.

    The smallest page is written first, in this process (it compiles the templates the
    writers inherit); the others go in ``2 nproc`` chunks balanced by source size, heaviest
    first, each resolved here and written by a forked process, which returns the
    ``sphinx_tippy`` data of its pages.
    """
    env = self.env
    sizes = {d: _size(env, d) for d in docnames}
    first = min(docnames, key=lambda d: (sizes[d], d))
    self.app.phase = BuildPhase.RESOLVING
    doctree = env.get_and_resolve_doctree(first, self)
    self.app.phase = BuildPhase.WRITING
    self.write_doc_serialized(first, doctree)
    self.write_doc(first, doctree)
    rest = {d: s for d, s in sizes.items() if d != first}

    def write_process(docs):
        self.app.phase = BuildPhase.WRITING
        for docname, tree in docs:
            self.write_doc(docname, tree)
        pages = getattr(self.env, "tippy_data", {}).get("pages", {})
        return {d: pages[d] for d, _ in docs if d in pages}

    def merged(args, pages):
        if pages:
            self.env.tippy_data["pages"].update(pages)

    tasks = ParallelTasks(nproc)
    self.app.phase = BuildPhase.RESOLVING
    for chunk in balanced_chunks(rest, 2 * nproc):
        arg = []
        for docname in chunk:
            tree = env.get_and_resolve_doctree(docname, self)
            self.write_doc_serialized(docname, tree)
            arg.append((docname, tree))
        tasks.add_task(write_process, arg, merged)
    tasks.join()
    logger.info("")


# -- hover previews across incremental builds -----------------------------------------------
# sphinx_tippy keeps each page's preview data in the build environment, but only from the pages
# written in this build; the environment is saved before the writing.  A rebuild that writes a
# few pages (a changed chapter, the index) would give their links to the other pages no preview.
# The data of every page are kept here, beside the environment, and read back at the next build;
# the pages written again replace theirs.
TIPPY_FILE = "tippy-pages.json"


def _tippy_encode(page: dict) -> dict:
    refs = sorted(page["refs_in_page"], key=lambda r: tuple((x is not None, x or "") for x in r))   # None: this page
    return {"element_id_map": page["element_id_map"], "refs_in_page": [list(r) for r in refs],
            "id_to_html": [[k, v] for k, v in page["id_to_html"].items()],
            "custom_in_page": sorted(page["custom_in_page"]), "wiki_titles": sorted(page["wiki_titles"]),
            "dois": sorted(page["dois"]), "rtd_urls": sorted(page["rtd_urls"]), "js_path": str(page["js_path"])}


def _tippy_decode(page: dict) -> dict:
    from pathlib import Path
    return {"element_id_map": dict(page["element_id_map"]), "refs_in_page": {tuple(r) for r in page["refs_in_page"]},
            "id_to_html": {k: v for k, v in page["id_to_html"]}, "custom_in_page": set(page["custom_in_page"]),
            "wiki_titles": set(page["wiki_titles"]), "dois": set(page["dois"]), "rtd_urls": set(page["rtd_urls"]),
            "js_path": Path(page["js_path"])}


def _tippy_load(app, env, docnames):
    """Before reading: the preview data of the pages of the last build (those still in the book whose
    preview script is still there); a missing or unreadable file means none."""
    import json
    from pathlib import Path

    if "sphinx_tippy" not in app.extensions or getattr(app.builder, "format", "") != "html":
        return
    from sphinx_tippy import get_tippy_data
    pages = get_tippy_data(app)["pages"]
    try:
        saved = json.loads((Path(app.doctreedir) / TIPPY_FILE).read_text())
        kept = {name: _tippy_decode(page) for name, page in saved.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return
    for name, page in kept.items():
        if name not in pages and name in env.found_docs and page["js_path"].exists():
            pages[name] = page


def _tippy_save(app, exception):
    import json
    from pathlib import Path

    if exception is not None or "sphinx_tippy" not in app.extensions or getattr(app.builder, "format", "") != "html":
        return
    from sphinx_tippy import get_tippy_data
    pages = get_tippy_data(app)["pages"]
    data = {name: _tippy_encode(page) for name, page in pages.items() if name in app.env.found_docs}
    target = Path(app.doctreedir) / TIPPY_FILE
    tmp = target.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, sort_keys=True))
    os.replace(tmp, target)


def _configure(app):
    n = jobs()
    if n <= 1 or not parallel_available:
        return
    app.parallel = max(app.parallel, n)
    for name in READ_SAFE:
        if name in app.extensions:
            app.extensions[name].parallel_read_safe = True
    if tuple(sphinx.version_info[:2]) == VERIFIED_SPHINX:
        app.builder._read_parallel = types.MethodType(_read_parallel, app.builder)
        if getattr(app.builder, "format", "") == "html":
            if "sphinx_tippy" in app.extensions:
                from sphinx_tippy import get_tippy_data
                get_tippy_data(app)          # the dict the writers' pages are merged into
            app.builder._write_parallel = types.MethodType(_write_parallel, app.builder)
    elif "sphinx_tippy" in app.extensions and getattr(app.builder, "format", "") == "html":
        # without the merge above, forked writers would lose the hover previews: write serially
        app.extensions["sphinx_tippy"].parallel_write_safe = False


def setup(app):
    app.connect("builder-inited", _configure)
    app.connect("env-before-read-docs", _tippy_load)
    app.connect("build-finished", _tippy_save, priority=900)   # after sphinx_tippy has written the scripts
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
