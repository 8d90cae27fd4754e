"""Benchmark: building the book from scratch.

Two modes.

``bench_build.py`` (default)
    Quick and full fidelity, each built once into a fresh temporary folder (no cache of any
    kind) from this tree: wall time and the machine's busy and idle CPU seconds during the
    build (from ``/proc/stat``; on a shared machine "busy" includes other work).  Targets:
    quick <= 30 s, full <= 120 s on this 2-core machine.

``bench_build.py vs --rev REV [--repeats 3] [--fidelity full]``
    This tree against git revision ``REV`` (extracted with ``git archive``), each built from
    scratch with its own ``build.py``, alternately (this tree first in odd pairs, REV first in
    even ones), so that a machine shared with other work slows both alike.  Prints each pair's
    wall times and ratio (this tree / REV), and the median ratio.

Run: ``.venv/bin/python tests/benchmarks/bench_build.py`` (about 2-3 minutes), or
``.venv/bin/python tests/benchmarks/bench_build.py vs --rev HEAD~3`` (about 8 minutes a pair at full
fidelity).
"""

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _cpu():
    with open("/proc/stat") as fh:
        v = [int(x) for x in fh.readline().split()[1:]]
    busy, idle = sum(v) - v[3] - v[4], v[3] + v[4]
    return busy / os.sysconf("SC_CLK_TCK"), idle / os.sysconf("SC_CLK_TCK")


def build(root: Path, fidelity: str, *extra, keep: Path | None = None):
    """One build of the tree ``root`` from scratch; (wall, busy, idle) seconds; ``keep``: copy its figures there."""
    with tempfile.TemporaryDirectory(prefix="ff-bench-build-") as tmp:
        b0, i0 = _cpu()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(root / "book" / "_tools" / "build.py"), "--root", str(root),
                               "--fidelity", fidelity, "--out", f"{tmp}/site", *extra],
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
        b1, i1 = _cpu()
        if proc.returncode != 0:
            raise SystemExit(f"build failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        assert (Path(tmp) / "_build" / "html" / "index.html").exists()
        if keep is not None:
            shutil.rmtree(keep, ignore_errors=True)
            shutil.copytree(Path(tmp) / "site" / "figures", keep)
    return wall, b1 - b0, i1 - i0


def scratch_builds():
    rows = [(f"{fid}, this tree", build(ROOT, fid)) for fid in ("quick", "full")]
    print(f"{'build from scratch':30s} {'wall (s)':>9s} {'busy cpu-s':>11s} {'idle cpu-s':>11s}")
    for name, (wall, busy, idle) in rows:
        print(f"{name:30s} {wall:9.1f} {busy:11.1f} {idle:11.1f}")
    q, full = rows[0][1][0], rows[1][1][0]
    print(f"targets: quick {q:.1f} s <= 30 s: {'met' if q <= 30 else 'NOT met'}; "
          f"full {full:.1f} s <= 120 s: {'met' if full <= 120 else 'NOT met'}")


def versus(rev: str, repeats: int, fidelity: str, keep: Path | None):
    with tempfile.TemporaryDirectory(prefix="ff-bench-rev-") as tmp:
        archive = Path(tmp) / "tree.tar"
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev], check=True)
        other = Path(tmp) / "tree"
        with tarfile.open(archive) as tar:
            tar.extractall(other, filter="data")
        print(f"this tree against {rev}, {fidelity} fidelity, {repeats} alternating pairs, wall seconds from scratch")
        print(f"{'pair':>4s} {'this tree':>10s} {rev:>12s} {'ratio':>7s}", flush=True)
        ratios = []
        for i in range(repeats):
            order = [("new", ROOT), ("old", other)]
            walls = {k: build(tree, fidelity, keep=keep and keep / k)[0]
                     for k, tree in (order if i % 2 == 0 else order[::-1])}
            ratios.append(walls["new"] / walls["old"])
            print(f"{i + 1:4d} {walls['new']:10.1f} {walls['old']:12.1f} {ratios[-1]:7.3f}", flush=True)
        print(f"median ratio (this tree / {rev}): {statistics.median(ratios):.3f} over {len(ratios)} pairs "
              f"(range {min(ratios):.3f} .. {max(ratios):.3f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="mode")
    vs = sub.add_parser("vs", help="this tree against an older revision, alternating")
    vs.add_argument("--rev", required=True)
    vs.add_argument("--repeats", type=int, default=3)
    vs.add_argument("--fidelity", choices=("quick", "full"), default="full")
    vs.add_argument("--keep-figures", type=Path, help="copy each side's last figures to DIR/new and DIR/old")
    args = ap.parse_args(argv)
    if args.mode == "vs":
        versus(args.rev, args.repeats, args.fidelity, args.keep_figures)
    else:
        scratch_builds()


if __name__ == "__main__":
    main()
