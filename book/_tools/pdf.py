#!/usr/bin/env python
"""PDF of the whole book from the executed notebooks of the last build (``make pdf``).

Runs ``jupyter-book build --builder pdflatex`` (XeLaTeX, through latexmk) on the executed
site ``_build/site`` that ``build.py`` left -- the same notebooks as the HTML book -- and
writes ``_build/latex/book.pdf``.  Figures and display equations keep the book's numbers,
the bibliography is the paper's.  Prints the size and page count (``pdfinfo``).

Usage: ``python book/_tools/pdf.py [--site DIR]`` (``make pdf`` builds the site first).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "book" / "_tools"


def pdf_path(site: Path) -> Path:
    return site.parent / "latex" / "book.pdf"


def build(site: Path) -> Path:
    if not (site / "_toc.yml").exists():
        raise SystemExit(f"{site} holds no executed book: run `make book` (or build.py) first")
    env = dict(os.environ, FLAPPING_BOOK_ROOT=str(ROOT),
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(TOOLS)] +
                                          ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    cmd = [str(Path(sys.executable).parent / "jupyter-book"), "build", str(site), "--builder", "pdflatex",
           "--path-output", str(site.parent.parent), "-q"]
    proc = subprocess.run(cmd, env=env)
    out = pdf_path(site)
    if proc.returncode != 0 or not out.exists():
        raise SystemExit(f"PDF build failed (exit {proc.returncode}); see {site.parent / 'latex'}")
    return out


def info(pdf: Path) -> dict:
    text = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    pages = int(next(line.split()[-1] for line in text.splitlines() if line.startswith("Pages:")))
    return {"pages": pages, "bytes": pdf.stat().st_size}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--site", default=str(ROOT / "_build" / "site"), help="executed site (default _build/site)")
    args = ap.parse_args(argv)
    if shutil.which("xelatex") is None or shutil.which("latexmk") is None:
        raise SystemExit("XeLaTeX and latexmk are missing: run `make latex` (Debian packages)")
    pdf = build(Path(args.site).resolve())
    i = info(pdf)
    print(f"{pdf}: {i['pages']} pages, {i['bytes'] / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
