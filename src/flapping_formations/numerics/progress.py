"""Progress of long loops (a tqdm bar outside the book's pages) and the source revision recorded with results."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

__all__ = ["progress", "revision"]


def revision() -> str:
    """Source revision: ``FLAPPING_FORMATIONS_REVISION`` if set, else ``git describe`` of the package."""
    env = os.environ.get("FLAPPING_FORMATIONS_REVISION")
    if env:
        return env
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def progress(iterable, desc: str = "", total: int | None = None):
    """Iterate over ``iterable`` showing a progress bar (tqdm) outside the book's pages.

    For long parameter sweeps in a chapter: ``for d in figures.progress(d_values, "d sweep"):``.
    During a book build (``book/_tools/build.py`` sets ``FLAPPING_FORMATIONS_PROGRESS`` to
    a log file per chapter) the bar goes to that file and the build prints its latest
    state with the chapter's name; otherwise it goes to standard error.  The bar never
    becomes an output cell of the executed notebook.

    Parameters
    ----------
    iterable : iterable
        The values to loop over (yielded unchanged).
    desc : str
        Short label of the loop, shown before the bar.
    total : int, optional
        Number of items, if ``len(iterable)`` is not defined.
    """
    import sys

    from tqdm import tqdm

    target = os.environ.get("FLAPPING_FORMATIONS_PROGRESS")
    if not target:
        yield from tqdm(iterable, desc=desc, total=total, file=sys.stderr, mininterval=1.0)
        return
    with open(target, "a", buffering=1) as fh:
        yield from tqdm(iterable, desc=desc, total=total, file=fh, mininterval=1.0, ascii=True, ncols=100)

