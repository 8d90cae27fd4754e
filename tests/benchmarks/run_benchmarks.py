"""Run the benchmark scripts of this folder and record what each printed.

    python tests/benchmarks/run_benchmarks.py [NAME ...] [--vs OLD_SRC] [--record]

Each ``bench_*.py`` (or those whose name contains one of ``NAME``) runs in its own process with
its default arguments, its output streamed to the terminal.  ``bench_engines.py`` compares two
trees and runs only with ``--vs`` (the other tree's ``src`` folder).  With ``--record`` the
output of every script that finished is written to ``results/<script>.json`` with the command,
the date, the revision, the machine and its load before and after: the book's Performance page
is generated from those files and nothing else.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
RESULTS = HERE / "results"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def machine() -> dict:
    """What the numbers were measured on."""
    import numpy
    import scipy
    return {"cpu": _cpu_model(), "cores": os.cpu_count(), "memory_gib": _memory_gib(),
            "system": f"{platform.system()} {platform.release()}", "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__,
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}


def revision() -> str:
    def git(*a):
        return subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True).stdout.strip()
    rev = git("rev-parse", "--short", "HEAD") or "unknown"
    return rev + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def run(script: Path, args: list[str], record: bool) -> int:
    command = ["python", str(script.relative_to(ROOT)), *args]
    print(f"=== {' '.join(command)}", flush=True)
    started = datetime.datetime.now(datetime.timezone.utc)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(script), *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:
        print(line, end="", flush=True)
        lines.append(line)
    rc = proc.wait()
    seconds = time.perf_counter() - t0
    print(f"=== {script.name}: exit {rc} after {seconds:.0f} s\n", flush=True)
    if record and rc == 0:
        RESULTS.mkdir(exist_ok=True)
        entry = {"script": script.name, "command": " ".join(command), "doc": (_docline(script)),
                 "started_utc": started.strftime("%Y-%m-%d %H:%M UTC"), "seconds": round(seconds, 1),
                 "revision": revision(), "machine": machine(),
                 "load_average_before": [round(x, 2) for x in load0],
                 "load_average_after": [round(x, 2) for x in os.getloadavg()], "output": "".join(lines)}
        tmp = RESULTS / f".{script.stem}.json.tmp"
        tmp.write_text(json.dumps(entry, indent=1) + "\n")
        tmp.replace(RESULTS / f"{script.stem}.json")
    return rc


def _docline(script: Path) -> str:
    import ast
    doc = ast.get_docstring(ast.parse(script.read_text())) or ""
    return doc.strip().splitlines()[0] if doc.strip() else script.stem


def _cell(text) -> str:
    return " ".join(str(text).split()).replace("|", r"\|")


def report(results_dir: Path = RESULTS) -> str:
    """The recorded results as Markdown: a summary table, then each script's output with its
    command, date, revision, machine and load (the book's Performance page shows this)."""
    results = [json.loads(p.read_text()) for p in sorted(Path(results_dir).glob("*.json"))]
    for r in results:                   # the script's description as it reads now (its output as recorded)
        if (HERE / r["script"]).exists():
            r["doc"] = _docline(HERE / r["script"])
    if not results:
        return "No benchmark has been recorded in this checkout: `make benchmark` records them."
    out = ["| script | what it measures | recorded | revision | run time |", "|---|---|---|---|---|"]
    out += [f"| `{r['script']}` | {_cell(r['doc'])} | {r['started_utc']} | `{r['revision']}` | {r['seconds']:.0f} s |"
            for r in results]
    for r in results:
        m = r["machine"]
        load = " / ".join(", ".join(f"{v:g}" for v in r[k]) for k in ("load_average_before", "load_average_after"))
        out += ["", f"**`{r['script']}`**: {_cell(r['doc'])}", "",
                "| command | recorded | machine | load (1, 5, 15 min) before / after |", "|---|---|---|---|",
                f"| `{r['command']}` | {r['started_utc']}, revision `{r['revision']}` | {_cell(m['cpu'])}, "
                f"{m['cores']} cores, {m['memory_gib']} GiB; Python {m['python']}, NumPy {m['numpy']}, "
                f"SciPy {m['scipy']} | {load} |", "", "~~~~text", r["output"].rstrip(), "~~~~"]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help="run only the scripts whose file name contains one of these")
    ap.add_argument("--vs", type=Path, help="the other tree's src folder, for bench_engines.py")
    ap.add_argument("--record", action="store_true", help="write results/<script>.json for the Performance page")
    ap.add_argument("--names-env", metavar="VAR", help="also read NAMEs, space-separated, from environment variable VAR")
    a = ap.parse_args(argv)
    if a.names_env:
        a.names += os.environ.get(a.names_env, "").split()
    known = [s.name for s in HERE.glob("bench_*.py")]
    unknown = [n for n in a.names if not any(n in k for k in known)]
    if unknown:
        ap.error(f"no benchmark script matches {', '.join(map(repr, unknown))}; the scripts are {', '.join(sorted(known))}")
    failed = []
    for script in sorted(HERE.glob("bench_*.py")):
        if a.names and not any(n in script.name for n in a.names):
            continue
        args = []
        if script.name == "bench_engines.py":
            if a.vs is None:
                print("=== bench_engines.py skipped: it compares two trees; give --vs OLD_SRC\n", flush=True)
                continue
            if not (a.vs / "flapping_formations").is_dir():
                ap.error(f"--vs must be a src folder holding flapping_formations; got {a.vs}")
            args = ["--vs", str(a.vs.resolve())]
        if run(script, args, a.record):
            failed.append(script.name)
    if failed:
        print(f"failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
