"""Running a command as another user (the tests of read-only folders and caches, run as root).

The other user must be able to read the checkout and the environment: a clone inside a folder only
its owner may enter (``mktemp -d`` makes one, mode 700) cannot be, and those checks then do not apply.
"""

from __future__ import annotations

import functools
import os
import pwd
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def as_user(argv, user: str = "nobody") -> list:
    """``argv`` run as ``user`` (real and effective ids, no supplementary groups)."""
    pw = pwd.getpwnam(user)
    return ["setpriv", f"--reuid={pw.pw_uid}", f"--regid={pw.pw_gid}", "--clear-groups", *argv]


@functools.lru_cache(maxsize=None)
def unavailable(user: str = "nobody") -> str | None:
    """Why this run cannot act as ``user`` on this checkout, or None when it can: not root, no
    ``setpriv``, or ``user`` cannot run this environment's Python on the package and the build."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        return "needs root and setpriv"
    probe = ("import flapping_formations, pathlib; "
             f"pathlib.Path({str(REPO / 'book' / '_tools' / 'build.py')!r}).read_bytes()")
    if subprocess.run(as_user([sys.executable, "-c", probe], user), capture_output=True).returncode != 0:
        return f"user {user!r} cannot read this checkout or its environment (a folder above it is private)"
    return None
