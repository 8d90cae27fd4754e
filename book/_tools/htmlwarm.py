"""A ``jupyter-book`` process started before the chapters run, that has imported what the HTML
step needs and waits to be told to build.

``jupyter-book build`` spends its first seconds importing (Jupyter Book, Sphinx and its
extensions, the theme, then, for the API page, every module of ``flapping_formations`` with
NumPy, SciPy, SymPy and Matplotlib), and it can only start once every chapter has run.
``build.py`` starts this process when the chapters start, at the lowest priority, so the
imports use the cores only when the chapters leave them idle (while the first kernels
start, and in the last seconds of the execution, when fewer chapters than cores are left);
it returns to normal priority to build.  (Only root may raise a priority again, so for
other users it imports at normal priority.)

Protocol: one line on stdin, a JSON list of the ``jupyter-book`` arguments; the process then
runs exactly ``jupyter-book <arguments>`` (the same entry point as the command) and exits
with its status.  End of input without a line: exit 0, having built nothing (the build
failed or was interrupted before the HTML step).
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys

# what `jupyter-book build` imports for this book, heaviest first; a missing one is imported later or never
PRELOAD = ("jupyter_book.cli.main", "sphinx.application", "sphinx.builders.html", "sphinx.ext.autodoc",
           "myst_nb.sphinx_ext", "myst_parser.parsers.sphinx_", "sphinx_book_theme", "pydata_sphinx_theme",
           "sphinx_design", "sphinxcontrib.bibtex", "sphinx_tippy", "bs4", "PIL.Image")


def preload() -> None:
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    try:
        from paperrefs import import_package    # the book's extension does the same before reading
        import_package()
    except ImportError:
        pass


def main() -> int:
    from kernelfork import die_with_parent     # beside this file
    die_with_parent()          # a build killed outright takes this process with it
    # Ctrl-C reaches the whole process group: build.py ends this process itself (it has built
    # nothing yet), so no KeyboardInterrupt traceback from the middle of an import
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if os.geteuid() == 0:      # only idle cores until told to build (and back: root only may raise it)
        os.nice(19)
    preload()
    line = sys.stdin.readline()
    if not line.strip():
        return 0
    argv = json.loads(line)
    if os.geteuid() == 0:
        os.setpriority(os.PRIO_PROCESS, 0, 0)   # the build itself at normal priority
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from jupyter_book.cli.main import main as jupyter_book
    sys.argv = ["jupyter-book", *argv]
    try:
        jupyter_book()
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
