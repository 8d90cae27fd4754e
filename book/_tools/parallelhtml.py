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
    out = [sorted(b, key=order.__getitem__) for _, b in sorted(zip(load, bins), key=lambda lb: -lb[0]) if b]
    return out


def _read_parallel(self, docnames, nproc):
    """Sphinx 7.4's ``Builder._read_parallel`` with chunks balanced by source size, merged in
    the order a serial build reads the pages.

    Sphinx merges each chunk's environment as the chunk finishes, so whatever is numbered in
    merge order (the unique names of images under ``_images``, for one) depends on which
    process finished first.  Here each page is merged on its own, in sorted order, once all
    are read: the same names as a serial build, every time.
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
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
