"""The Performance page is generated from recorded benchmark output (tests/benchmarks/run_benchmarks.py)."""

import json
import subprocess
import sys
from pathlib import Path

from markdown_it import MarkdownIt

HERE = Path(__file__).parent / "benchmarks"
sys.path.insert(0, str(HERE))
import run_benchmarks  # noqa: E402


def _tables(md):
    rows, row = [], None
    for t in MarkdownIt("commonmark").enable("table").parse(md):
        if t.type == "tr_open":
            row = []
        elif t.type == "inline" and row is not None:
            row.append(t.content)
        elif t.type == "tr_close":
            rows.append(row)
            row = None
    return rows


def test_a_recorded_run_is_shown_verbatim_with_its_context(tmp_path):
    script = tmp_path / "bench_echo.py"
    script.write_text('"""Benchmark: echo | a pipe in the first line."""\nprint("ratio | new/old: 1.25")\n')
    run_benchmarks.RESULTS, saved = tmp_path / "results", run_benchmarks.RESULTS
    run_benchmarks.ROOT, root = tmp_path, run_benchmarks.ROOT
    try:
        assert run_benchmarks.run(script, [], record=True) == 0
    finally:
        run_benchmarks.RESULTS, run_benchmarks.ROOT = saved, root
    entry = json.loads((tmp_path / "results" / "bench_echo.json").read_text())
    assert entry["output"] == "ratio | new/old: 1.25\n" and entry["machine"]["cores"] >= 1
    md = run_benchmarks.report(tmp_path / "results")
    rows = _tables(md)
    assert {len(r) for r in rows[:2]} == {5} and {len(r) for r in rows[2:]} == {4}    # '|' kept inside cells
    assert rows[1][1] == "Benchmark: echo | a pipe in the first line."
    assert "~~~~text\nratio | new/old: 1.25\n~~~~" in md


def test_a_failed_run_records_nothing_and_unknown_names_are_refused(tmp_path):
    script = tmp_path / "bench_fail.py"
    script.write_text("raise SystemExit(3)\n")
    run_benchmarks.RESULTS, saved = tmp_path / "results", run_benchmarks.RESULTS
    run_benchmarks.ROOT, root = tmp_path, run_benchmarks.ROOT
    try:
        assert run_benchmarks.run(script, [], record=True) == 3
    finally:
        run_benchmarks.RESULTS, run_benchmarks.ROOT = saved, root
    assert not (tmp_path / "results").exists()
    proc = subprocess.run([sys.executable, str(HERE / "run_benchmarks.py"), "no-such-bench"], capture_output=True,
                          text=True)
    assert proc.returncode == 2 and "no benchmark script matches 'no-such-bench'" in proc.stderr
