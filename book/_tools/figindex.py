"""The book's index of paper figures and checked equations, generated from the sources.

Used by the executed root page (``book/index.md``) and by the tests.  It reads

* the paper's figure list (``paper_figures.yml`` beside this file, the labels of
  ``../shared/FIGURES.md``),
* the ``figures.save_figure(fig, "<label>", ...)`` calls in the chapter sources listed
  in ``_toc.yml`` -- so a chapter added to the table of contents appears here without
  editing anything,
* the errata checks (``flapping_formations.errata.all_checks()``),

and maps every figure and every check to the chapter that rebuilds or checks it, with
a status, in the one vocabulary of :mod:`flapping_formations.errata.registry`.  A check
carries its severity (``agrees``, ``substantive error``, ``typo``, ``imprecise wording``,
``notation``) and the reproduction report's word for it (``reproduced``, ``corrected``,
``differs``; see ``REPORT`` there).  A figure is ``not yet rebuilt`` when no chapter saves
it, else the report word of the worst check that names the figure's label in its
``where``, ``key`` or ``numbers["figure"]`` (``differs`` before ``corrected`` before
``reproduced``), else ``reproduced``; a figure beyond the paper is ``extended``.
:func:`flapping_formations.errata.pages.verdict_counts` is the one sentence of counts that the index, the errata and the
reproduction report print.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml
# the errata layer writes the vocabulary, the links to its entries and the prose; these tables use them
from flapping_formations.errata.pages import ERRATA_SECTION, STATUS_ORDER, errata_link, verdict_counts
from flapping_formations.errata.prose import plain
from flapping_formations.errata.registry import REPORT, REPORT_STATUSES

TOOLS = Path(__file__).resolve().parent
BOOK = TOOLS.parent
ROOT = BOOK.parent

# files the index page depends on besides the modules it imports (read by build.py); the whole
# package, because cached_checks() may answer without importing the errata modules
DEPENDENCIES = ["book/*.md", "book/_tools/paper_figures.yml", "_toc.yml", "src/flapping_formations/**/*.py",
                "environment.lock"]

# the figure (a name, or a call such as plots.fleet_cohesion(ens, rho=rho)), then its label
CODE_CELL = re.compile(r"^```\{code-cell\}[^\n]*\n(.*?)^```", re.M | re.S)


def published_figures(text: str) -> list[tuple[int, str]]:
    """(offset in ``text``, label) of every figure a chapter source saves, in reading order: the label
    of each ``publish(plot, "label", ...)`` / ``save_figure(fig, "label", ...)`` call of its code
    cells, read from the cell's syntax tree (a plot built inline with quoted labels of its own is
    not mistaken for the figure's label)."""
    import ast
    found = []
    for cell in CODE_CELL.finditer(text):
        body = cell.group(1)
        lines = [line for line in body.splitlines()]
        code = "\n".join("" if line.startswith(":") else line for line in lines)   # cell options (:tags:)
        try:
            tree = ast.parse(code)
        except SyntaxError:
            continue
        starts = [0]
        for line in lines:
            starts.append(starts[-1] + len(line) + 1)
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "attr", getattr(node.func, "id", None))
            if name not in ("publish", "save_figure"):
                continue
            arg = node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "label"), None)
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found.append((cell.start(1) + starts[node.lineno - 1] + node.col_offset, arg.value))
    return sorted(found)


def published_labels(text: str) -> list[str]:
    """The labels of :func:`published_figures`, in reading order."""
    return [label for _, label in published_figures(text)]



def paper_cite(text: str) -> str:
    """``text`` with the paper's label names replaced by the paper's numbers (``paper.cite_labels``)."""
    import paper   # beside this file: the paper's numbering from its LaTeX source
    return paper.cite_labels(text)


def cached_checks(root: Path = ROOT):
    """``flapping_formations.errata.all_checks()``, computed once per content of the package and the lock
    (kept as JSON in the package's verified disk cache: :mod:`flapping_formations.errata.stored`)."""
    from flapping_formations.errata import stored
    return stored.cached_checks(sorted((root / "src" / "flapping_formations").rglob("*.py")) + [root / "environment.lock"])


def paper_figures() -> list[dict]:
    """The paper's figures: dicts with ``number``, ``label``, ``title``, in paper order."""
    return yaml.safe_load((TOOLS / "paper_figures.yml").read_text())


def toc_pages(root: Path = ROOT) -> list[str]:
    """Every page named in ``_toc.yml`` (root page first, then parts, chapters, sections)."""
    toc = yaml.safe_load((root / "_toc.yml").read_text())
    names = [toc["root"]]
    for part in toc.get("parts", [{"chapters": toc.get("chapters", [])}]):
        for ch in part.get("chapters", []):
            names.append(ch["file"])
            names.extend(s["file"] for s in ch.get("sections", []))
    return names


def toc_chapters(root: Path = ROOT) -> list[str]:
    """Pages of the table of contents that have a source (in order)."""
    names = toc_pages(root)
    return [n for n in names if (root / "book" / f"{n}.md").exists()]


def chapter_title(name: str, root: Path = ROOT) -> str:
    for line in (root / "book" / f"{name}.md").read_text().splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return name


def figure_labels(root: Path = ROOT) -> dict[str, list[str]]:
    """Label -> chapters (in table-of-contents order) whose source saves a figure under it."""
    out: dict[str, list[str]] = {}
    for name in toc_chapters(root):
        path = root / "book" / f"{name}.md"
        if not path.exists():
            continue
        for label in published_labels(path.read_text()):
            out.setdefault(label, [])
            if name not in out[label]:
                out[label].append(name)
    return out


def check_status(check) -> str:
    """The check's severity (one of ``SEVERITIES``)."""
    return check.verdict


def report_status(check) -> str:
    """The reproduction report's word for a check (``REPORT`` of its severity)."""
    return REPORT[check.verdict]







def _mentions(check, label: str) -> bool:
    fig = (check.numbers or {}).get("figure") if isinstance(check.numbers, dict) else None
    pattern = re.compile(rf"(?<![\w]){re.escape(label)}(?![\w])")
    return fig == label or bool(pattern.search(check.where)) or bool(pattern.search(check.key))


def figure_rows(checks, root: Path = ROOT) -> list[dict]:
    """One row per paper figure, then one per extra (beyond-the-paper) figure of the book."""
    labels = figure_labels(root)
    rows = []
    for fig in paper_figures():
        chs = labels.get(fig["label"], [])
        related = [c for c in checks if _mentions(c, fig["label"])]
        if not chs:
            status = "not yet rebuilt"
        else:
            statuses = [report_status(c) for c in related]
            status = next((s for s in STATUS_ORDER if s in statuses), "reproduced")
        rows.append(dict(fig, chapters=chs, status=status, checks=[c.key for c in related], paper=True))
    known = {f["label"] for f in paper_figures()}
    for label, chs in labels.items():
        if label not in known:
            rows.append(dict(number=None, label=label, title="beyond the paper", chapters=chs,
                             status="extended", checks=[], paper=False))
    return rows


def _chapter_links(chs, root: Path = ROOT) -> str:
    return ", ".join(f"{{doc}}`{chapter_title(c, root)} <{c}>`" for c in chs) or "—"


def _status_link(status: str, errata: bool) -> str:
    if status in ERRATA_SECTION and errata:
        return f'<a href="errata.html#{ERRATA_SECTION[status]}">{status}</a>'
    return status


def figure_table(checks, root: Path = ROOT) -> str:
    """Markdown table: paper figure -> chapter and status."""
    chapters = set(toc_chapters(root))
    errata = "errata" in chapters
    lines = ["| fig. | paper label: what it shows | rebuilt in | status |", "|---|---|---|---|"]
    for r in figure_rows(checks, root):
        if not r["paper"]:
            continue
        status = r["status"]
        if r["checks"]:
            by = {c.key: c for c in checks}
            status += "<br><small>checks: " + ", ".join(
                errata_link(by[k]) if errata else f"`{k}`" for k in r["checks"]) + "</small>"
        title = plain(r["title"]).replace("|", chr(92) + "|")
        lines.append(f"| {r['number']} | `{r['label']}`: {title} | {_chapter_links(r['chapters'], root)} "
                     f"| {status} |")
    extra = [r for r in figure_rows(checks, root) if not r["paper"]]
    out = "\n".join(lines)
    if extra:
        out += "\n\nFigures beyond the paper: " + "; ".join(
            f"`{r['label']}` ({_chapter_links(r['chapters'], root)})" for r in extra) + "."
    return out


def check_table(checks, root: Path = ROOT) -> str:
    """Markdown table: every checked equation or claim -> chapter and status."""
    chapters = set(toc_chapters(root))
    errata = "errata" in chapters
    lines = ["| check | status | shown in | where in the paper |", "|---|---|---|---|"]
    for c in checks:
        ch = _chapter_links([c.chapter], root) if c.chapter in chapters else (c.chapter or "—")
        key = errata_link(c) if errata else f"`{c.key}`"
        lines.append(f"| {key} | {_status_link(check_status(c), errata)} | {ch} | "
                     f"{plain(paper_cite(c.where)).replace('|', chr(92) + '|')} |")
    return "\n".join(lines)


def summary(checks, root: Path = ROOT) -> str:
    rows = figure_rows(checks, root)
    paper = [r for r in rows if r["paper"]]
    n_rebuilt = sum(r["status"] != "not yet rebuilt" for r in paper)
    figs = {s: sum(r["status"] == s for r in rows) for s in REPORT_STATUSES}
    missing = [r["label"] for r in paper if r["status"] == "not yet rebuilt"]
    text = (f"{n_rebuilt} of the paper's {len(paper)} figures are rebuilt by this book "
            f"({', '.join(f'{figs[s]} {s}' for s in REPORT_STATUSES)}); {verdict_counts(checks)}")
    if missing:
        text += " Not yet rebuilt: " + ", ".join(f"`{m}`" for m in missing) + "."
    return text


def figure_titles(root: Path = ROOT) -> dict[str, str]:
    """Label -> what the figure shows, in a few words: the paper's title for a paper figure, else the
    heading of the section of the chapter source in which the figure is published."""
    titles = {f["label"]: f["title"] for f in paper_figures()}
    out = {}
    for name in toc_chapters(root):
        text = (root / "book" / f"{name}.md").read_text()
        cells = [(m.start(), m.end()) for m in re.finditer(r"^```\{code-cell\}.*?^```", text, re.M | re.S)]
        heads = [(m.start(), m.group(1).strip()) for m in re.finditer(r"^#{1,3} (.+)$", text, re.M)
                 if not any(a <= m.start() < b for a, b in cells)]          # not a comment in a code cell
        for start, label in published_figures(text):
            above = [h for pos, h in heads if pos < start]
            out.setdefault(label, titles.get(label) or (above[-1] if above else chapter_title(name, root)))
    return out


_UNICODE = {r"\gamma": "γ", r"\chi": "χ", r"\sigma": "σ", r"\infty": "∞", r"\lvert ": "|", r"\lvert": "|", r"\rvert": "|",
            "^*": "∗"}


def _plain_words(title: str) -> str:
    """A title with TeX as words a screen reader can say: Greek letters, no dollars, sub- and superscript marks."""
    for tex, char in _UNICODE.items():
        title = title.replace(tex, char)
    return re.sub(r"\\[A-Za-z]+|[$\\{}^_\"]", "", title)


def gallery(root: Path = ROOT) -> str:
    """MyST grid of every figure of the book, in reading order: a thumbnail linking to the figure.

    The thumbnails (``figures/thumbs/<label>.png``) are made from the saved PNGs when the
    pages are built (``paperrefs.make_thumbnails``); each card says what the figure shows
    (:func:`figure_titles`) and gives its number.
    """
    cards = []
    titles = figure_titles(root)
    for label in figure_labels(root):
        title = titles.get(label, label)
        alt = _plain_words(title)
        cards.append(f":::{{grid-item-card}}\n:link: {label}\n:link-type: ref\n:link-alt: \"{alt}\"\n:img-top: figures/thumbs/{label}.png\n"
                     f":img-alt: \"thumbnail: {alt}\"\n:class-body: gallery-caption\n\n"
                     f"{title}\n\n<small>{{numref}}`{label}`</small>\n:::")
    # the gallery is a web page's table of figures; the PDF has its numbered figures and no thumbnails
    return ("`````{only} html\n::::{grid} 2 3 4 4\n:gutter: 2\n\n" + "\n\n".join(cards) + "\n::::\n`````\n")


def report_figure_table(checks, root: Path = ROOT, *, paper: bool = True) -> str:
    """Markdown table of the reproduction report: the paper's figures and their words (``paper=True``),
    or the book's own figures, each with the section it answers (their claims are checked in their chapters)."""
    chapters = set(toc_chapters(root))
    by = {c.key: c for c in checks}
    if not paper:
        titles = figure_titles(root)
        lines = ["| book figure | what it shows | chapter |", "|---|---|---|"]
        lines += [f"| {{numref}}`{r['label']}` | {plain(titles.get(r['label'], '')).replace('|', chr(92) + '|')} "
                  f"| {_chapter_links(r['chapters'], root)} |" for r in figure_rows(checks, root) if not r["paper"]]
        return "\n".join(lines)
    lines = ["| figure | what it shows | rebuilt in | status | decided by |", "|---|---|---|---|---|"]
    for r in figure_rows(checks, root):
        if not r["paper"]:
            continue
        # a link to the figure in the book: no long code label
        name = f"{{ref}}`paper Fig. {r['number']} <{r['label']}>`"
        links = ", ".join(errata_link(by[k]) if "errata" in chapters else f"`{k}`" for k in r["checks"]) or "—"
        title = plain(r["title"]).replace("|", chr(92) + "|")
        lines.append(f"| {name} | {title} | {_chapter_links(r['chapters'], root)} | {r['status']} | {links} |")
    return "\n".join(lines)


def report_claim_table(checks, root: Path = ROOT) -> str:
    """Markdown table of the reproduction report: every checked claim, its word, its severity and why."""
    chapters = set(toc_chapters(root))
    errata = "errata" in chapters
    lines = ["| claim | status | severity | why | shown in |", "|---|---|---|---|---|"]
    for c in checks:
        ch = _chapter_links([c.chapter], root) if c.chapter in chapters else (c.chapter or "—")
        key = errata_link(c) if errata else f"`{c.key}`"
        why = plain(c.why).replace("|", chr(92) + "|")
        lines.append(f"| {key} | {report_status(c)} | {c.verdict} | {why} | {ch} |")
    return "\n".join(lines)
