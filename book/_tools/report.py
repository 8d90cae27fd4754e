"""The execution report: what the build ran, how long it took, what came from the cache.

``build.py`` calls :func:`write` after executing the chapters; it writes
``_execution.json`` beside the executed notebooks.  The page ``book/execution.md`` shows
it through the ``execution-report`` directive of the Sphinx extension ``paperrefs``
(:func:`table_rows` and :func:`environment` are what it prints).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
import time
from pathlib import Path

FILE = "_execution.json"


def write(site: Path, lock: Path, chapters: list[str], executed: dict, stamps: dict, *, fidelity: str,
          jobs: int, seconds: float, revision: str) -> Path:
    """Record one build.  ``executed``: chapter -> seconds for the chapters run now; the others
    (notebook chapters) came from the cache, with the time of the run that made them."""
    rows = []
    for name in chapters:
        stamp = stamps.get(name) or {}
        if name in executed:
            rows.append({"chapter": name, "status": "executed", "cached": False, "seconds": round(executed[name], 2)})
        elif stamp:
            rows.append({"chapter": name, "status": "executed earlier", "cached": True,
                         "seconds": stamp.get("seconds")})
    data = {"rows": rows, "fidelity": fidelity, "jobs": jobs, "execution_seconds": round(seconds, 2),
            "python": sys.version.split()[0], "implementation": platform.python_implementation(),
            "platform": platform.platform(), "cpu_count": os.cpu_count(),
            "lock_sha256": hashlib.sha256(lock.read_bytes()).hexdigest(), "revision": revision,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    path = Path(site) / FILE
    path.write_text(json.dumps(data, indent=1))
    return path


def read(srcdir: Path) -> dict | None:
    path = Path(srcdir) / FILE
    return json.loads(path.read_text()) if path.exists() else None


def table_rows(data: dict) -> list[list[str]]:
    """Header and one row per chapter: chapter, status, run time, from the cache."""
    out = [["chapter", "status", "run time (s)", "from the cache"]]
    for r in data["rows"]:
        secs = "—" if r["seconds"] is None else f"{r['seconds']:.1f}"
        out.append([r["chapter"], r["status"], secs, "yes" if r["cached"] else "no"])
    return out


def environment(data: dict) -> list[tuple[str, str]]:
    return [("fidelity", data["fidelity"]), ("Python", f"{data['implementation']} {data['python']}"),
            ("platform", data["platform"]), ("CPU count", str(data["cpu_count"])),
            ("chapters run at once", str(data["jobs"])),
            ("execution wall time (s)", f"{data['execution_seconds']:.1f}"),
            ("environment.lock SHA-256 (first 16 hex digits)", data["lock_sha256"][:16]),
            ("source revision", data["revision"]),
            ("built", data["date"])]
