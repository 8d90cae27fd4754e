"""book/_tools/htmlbuild.py: Jupyter Book's HTML build with parallel reading keeps -W (a warning fails)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "book" / "_tools" / "htmlbuild.py"


def _book(tmp_path: Path, pages: dict[str, str]) -> Path:
    site = tmp_path / "site"
    site.mkdir()
    # the book's own configuration: its extensions (paperrefs declares the parallel safety of
    # those that do not), bibliography and static files
    shutil.copy2(ROOT / "_config.yml", site / "_config.yml")
    shutil.copy2(ROOT / "book" / "references.bib", site / "references.bib")
    shutil.copytree(ROOT / "book" / "_static", site / "_static")
    names = list(pages)
    toc = f"format: jb-book\nroot: {names[0]}\n"
    if names[1:]:
        toc += "chapters:\n" + "".join(f"  - file: {n}\n" for n in names[1:])
    (site / "_toc.yml").write_text(toc)
    for name, text in pages.items():
        (site / f"{name}.md").write_text(text)
    return site


def _run(site: Path, out: Path, jobs: int):
    return subprocess.run([sys.executable, str(SCRIPT), str(site), str(out), "--jobs", str(jobs)],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("jobs", [1, 2])
def test_pages_read_in_parallel_give_the_same_html(tmp_path, jobs):
    pages = {f"p{k}": f"# Page {k}\n\nSee {{doc}}`p{(k + 1) % 7}`.\n" for k in range(7)}
    site = _book(tmp_path, pages)
    proc = _run(site, tmp_path / "out", jobs)
    assert proc.returncode == 0, proc.stderr
    html = tmp_path / "out" / "_build" / "html"
    for k in range(7):
        text = (html / f"p{k}.html").read_text()
        assert f'href="p{(k + 1) % 7}.html"' in text


def test_a_warning_fails_the_build(tmp_path):
    site = _book(tmp_path, {"intro": "# Intro\n\nSee {doc}`no-such-page`.\n", "other": "# Other\n"})
    proc = _run(site, tmp_path / "out", 2)
    assert proc.returncode != 0
    assert "no-such-page" in proc.stderr


def test_a_folder_that_is_no_book_is_refused(tmp_path):
    proc = _run(tmp_path, tmp_path / "out", 1)
    assert proc.returncode == 2 and "_config.yml" in proc.stderr
    proc = _run(_book(tmp_path, {"intro": "# Intro\n"}), tmp_path / "out", 0)
    assert proc.returncode == 2 and "--jobs must be >= 1; got 0" in proc.stderr
