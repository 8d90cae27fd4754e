"""Benchmark: building the book from scratch (the targets of the book-as-a-product issue).

Three builds of this tree, each into a fresh temporary folder (no cache of any kind), one
after the other in this run:

1. quick fidelity, the project's defaults (kernels forked from the pre-imported server,
   cores + 1 workers);
2. quick fidelity with ``--no-kernel-server --jobs <cores>``: every kernel started the
   ordinary way (interpreter, ipykernel and the scientific imports paid per chapter), one
   worker per core -- the same code otherwise, so the ratio isolates the kernel start-up;
3. full fidelity, the project's defaults (the published book).

For each: wall time, and the machine's busy and idle CPU seconds during the build (from
``/proc/stat``: on a shared machine "busy" includes other work).  Targets: quick <= 30 s,
full <= 120 s on this 2-core machine.

Run: ``.venv/bin/python tests/benchmarks/bench_build.py``  (about 2-3 minutes).
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "book" / "_tools" / "build.py"


def _cpu():
    with open("/proc/stat") as fh:
        v = [int(x) for x in fh.readline().split()[1:]]
    busy, idle = sum(v) - v[3] - v[4], v[3] + v[4]
    return busy / os.sysconf("SC_CLK_TCK"), idle / os.sysconf("SC_CLK_TCK")


def build(fidelity, *extra):
    with tempfile.TemporaryDirectory(prefix="ff-bench-build-") as tmp:
        b0, i0 = _cpu()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(BUILD), "--fidelity", fidelity, "--out", f"{tmp}/site", *extra],
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
        b1, i1 = _cpu()
        if proc.returncode != 0:
            raise SystemExit(f"build failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        html = Path(tmp) / "_build" / "html" / "index.html"
        assert html.exists(), html
    return wall, b1 - b0, i1 - i0


def main():
    cores = os.cpu_count() or 2
    rows = [("quick, fork server, %d workers" % (cores + 1), build("quick")),
            ("quick, ordinary kernels, %d workers" % cores, build("quick", "--no-kernel-server", "--jobs", str(cores))),
            ("full, fork server, %d workers" % (cores + 1), build("full"))]
    print(f"{'build from scratch':40s} {'wall (s)':>9s} {'busy cpu-s':>11s} {'idle cpu-s':>11s}")
    for name, (wall, busy, idle) in rows:
        print(f"{name:40s} {wall:9.1f} {busy:11.1f} {idle:11.1f}")
    q, q0, full = rows[0][1][0], rows[1][1][0], rows[2][1][0]
    print(f"ratio ordinary / fork-server kernels (quick): {q0 / q:.2f}")
    print(f"targets: quick {q:.1f} s <= 30 s: {'met' if q <= 30 else 'NOT met'}; "
          f"full {full:.1f} s <= 120 s: {'met' if full <= 120 else 'NOT met'}")


if __name__ == "__main__":
    main()
