"""Benchmark: building the book from scratch.

Two modes.

``bench_build.py`` (default)
    Quick and full fidelity, each built once into a fresh temporary folder (no cache of any
    kind) from this tree: wall time and the machine's busy and idle CPU seconds during the
    build (from ``/proc/stat``; on a shared machine "busy" includes other work).  Targets:
    quick <= 30 s, full <= 120 s on this 2-core machine.

``bench_build.py kernel-launch --rev REV [--repeats 3] [--fidelity full]``
    The isolated fork-server benchmark behind the decision to remove it (issue 10): the tree
    of git revision ``REV`` (one that still had ``book/_tools/kernel_forkserver.py``) is
    extracted with ``git archive`` and built from scratch with its own ``build.py``,
    alternately with kernels forked from the pre-imported server (its default) and with
    ``--no-kernel-server`` (every kernel started the ordinary way), both with the same
    ``--jobs``; only the kernel launch differs.  Alternating pairs make the comparison fair
    on a machine shared with other work; the ratio is reported per pair, with its mean and
    spread.

Run: ``.venv/bin/python tests/benchmarks/bench_build.py`` (about 2-3 minutes), or
``.venv/bin/python tests/benchmarks/bench_build.py kernel-launch --rev 6e3ea1e`` (about
15-25 minutes at full fidelity).
"""

import argparse
import os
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


def build(root: Path, fidelity: str, *extra):
    """One build of the tree ``root`` from scratch; (wall, busy, idle) seconds."""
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
    return wall, b1 - b0, i1 - i0


def scratch_builds():
    rows = [(f"{fid}, this tree", build(ROOT, fid)) for fid in ("quick", "full")]
    print(f"{'build from scratch':30s} {'wall (s)':>9s} {'busy cpu-s':>11s} {'idle cpu-s':>11s}")
    for name, (wall, busy, idle) in rows:
        print(f"{name:30s} {wall:9.1f} {busy:11.1f} {idle:11.1f}")
    q, full = rows[0][1][0], rows[1][1][0]
    print(f"targets: quick {q:.1f} s <= 30 s: {'met' if q <= 30 else 'NOT met'}; "
          f"full {full:.1f} s <= 120 s: {'met' if full <= 120 else 'NOT met'}")


def kernel_launch(rev: str, repeats: int, fidelity: str, jobs: int):
    with tempfile.TemporaryDirectory(prefix="ff-bench-rev-") as tmp:
        archive = Path(tmp) / "tree.tar"
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev], check=True)
        tree = Path(tmp) / "tree"
        with tarfile.open(archive) as tar:
            tar.extractall(tree, filter="data")
        if not (tree / "book" / "_tools" / "kernel_forkserver.py").exists():
            raise SystemExit(f"revision {rev} has no kernel fork server to compare")
        print(f"revision {rev}, {fidelity} fidelity, --jobs {jobs} in both variants, {repeats} alternating pairs")
        print(f"{'pair':>4s} {'fork server (s)':>16s} {'ordinary (s)':>13s} {'saving':>8s}")
        savings, fork_walls, plain_walls = [], [], []
        for i in range(repeats):
            order = [("fork", ()), ("plain", ("--no-kernel-server",))]
            if i % 2:  # alternate which variant goes first
                order.reverse()
            walls = {k: build(tree, fidelity, "--jobs", str(jobs), *extra)[0] for k, extra in order}
            saving = 1.0 - walls["fork"] / walls["plain"]
            savings.append(saving)
            fork_walls.append(walls["fork"])
            plain_walls.append(walls["plain"])
            print(f"{i + 1:4d} {walls['fork']:16.1f} {walls['plain']:13.1f} {100 * saving:7.1f}%", flush=True)
        sd = statistics.stdev(savings) if len(savings) > 1 else float("nan")
        print(f"mean wall: fork server {statistics.mean(fork_walls):.1f} s, ordinary {statistics.mean(plain_walls):.1f} s")
        print(f"saving of the fork server: {100 * statistics.mean(savings):.1f} % +- {100 * sd:.1f} % "
              f"(mean +- sample std over {len(savings)} pairs; range {100 * min(savings):.1f} .. "
              f"{100 * max(savings):.1f} %); keep only if >= 20 %")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="mode")
    kl = sub.add_parser("kernel-launch", help="fork server vs ordinary kernels at an older revision")
    kl.add_argument("--rev", required=True)
    kl.add_argument("--repeats", type=int, default=3)
    kl.add_argument("--fidelity", choices=("quick", "full"), default="full")
    kl.add_argument("--jobs", type=int, default=(os.cpu_count() or 2) + 1)
    args = ap.parse_args(argv)
    if args.mode == "kernel-launch":
        kernel_launch(args.rev, args.repeats, args.fidelity, args.jobs)
    else:
        scratch_builds()


if __name__ == "__main__":
    main()
