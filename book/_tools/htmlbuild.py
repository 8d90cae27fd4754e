"""``jupyter-book build SITE --path-output OUT -W --keep-going -q``, with Sphinx reading pages in parallel.

Jupyter Book's command line has no ``--jobs``; its ``build_sphinx`` (which the command
calls) has.  This script makes the same call as the command for a book folder, plus
``jobs``: Sphinx then reads the pages in that many processes and writes them in this one
(``paperrefs.parallel_flags`` explains why the writing stays serial).  The output is the
same as the command's: the pages differ only in the random names sphinx_tippy gives its
data files and in which of two same-named images gets the suffix ``1``.

    python book/_tools/htmlbuild.py SITE OUT [--jobs N]     # writes OUT/_build/html
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("site", type=Path, help="the book folder (with _config.yml and _toc.yml)")
    ap.add_argument("out", type=Path, help="output folder: the HTML goes to OUT/_build/html")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes reading pages (>= 1)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1; got {args.jobs}")
    site = args.site.absolute()
    for name in ("_config.yml", "_toc.yml"):
        if not (site / name).is_file():
            ap.error(f"site must be a book folder with {name}; {site / name} does not exist")
    from jupyter_book.sphinx import build_sphinx
    from sphinx_external_toc.parsing import parse_toc_yaml

    toc = site / "_toc.yml"
    parse_toc_yaml(toc)     # a malformed table of contents fails here, with the parser's message
    result = build_sphinx(site, args.out.absolute() / "_build" / "html", use_external_toc=True, noconfig=True,
                          path_config=site / "_config.yml",
                          confoverrides={"external_toc_path": toc.as_posix(), "latex_individualpages": False},
                          builder="html", warningiserror=True, keep_going=True, quiet=True,
                          jobs=args.jobs)
    if isinstance(result, Exception):
        print(f"HTML build failed: {type(result).__name__}: {result}", file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
