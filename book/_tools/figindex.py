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
:func:`verdict_counts` is the one sentence of counts that the index, the errata and the
reproduction report print.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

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
from flapping_formations.errata.prose import broken  # noqa: E402
from flapping_formations.errata.registry import REPORT, REPORT_STATUSES, SEVERITIES, SEVERITY_MEANING  # noqa: E402

STATUS_ORDER = ("differs", "corrected", "reproduced")       # worst first: a figure takes its worst check's word
# the errata page's section (heading id) for each severity, in the order of the page
ERRATA_SECTION = {"substantive error": "substantive-errors", "typo": "typos-that-do-not-propagate",
                  "imprecise wording": "imprecise-wording", "notation": "notation-slips", "agrees": "claims-that-agree"}
REPORT_MEANING = {
    "reproduced": "the book gets what the paper prints",
    "corrected": "the paper's result stands; the book states the right form of a slip in its text",
    "differs": "the book's result differs from the printed one",
    "extended": "a figure beyond the paper",
}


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


def anchor(check) -> str:
    """HTML id of the check's entry on the errata page."""
    return "check-" + re.sub(r"[^A-Za-z0-9_-]", "-", check.key)


_GREEK = "Delta|gamma|sigma|epsilon|varphi|omega|theta|zeta|iota|beta|rho|chi|tau|phi|mu|pi"
_GREEK_RE = re.compile(rf"(?<![A-Za-z\\])({_GREEK})(?![A-Za-z])")
_FUNC_RE = re.compile(r"(?<![A-Za-z\\])(exp|cosh|sinh|tanh|cos|sin|cot|log|arg|sqrt|Abs)\(")
_E_NUM = re.compile(r"(?<![\w.])([-+]?\d+(?:\.\d+)?)[eE]([-+]?\d+)\b")
_CODE = re.compile(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)+(?:\(\))?")
_MATHY = re.compile(rf"[*^~|]|(?<![A-Za-z\\])(?:{_GREEK})(?![A-Za-z])|(?<![A-Za-z])(?:exp|cosh|sinh|tanh|cos|sin|cot|log|"
                    rf"sqrt|Abs)\(|(?<![\w.])\d+(?:\.\d+)?[eE][-+]?\d+\b|[A-Za-z]_\w|\boo\b")


def _to_tex(tok: str) -> str:
    """One token of ASCII mathematics (SymPy's sstr, or the evidence's shorthand) as TeX."""
    t = tok.replace("**", "^")
    t = re.sub(r"\^\(([^()]*)\)", r"^{(\1)}", t)
    t = re.sub(r"(?<![\w*])([dU])\*(?=\()", r"\1^*", t)   # d*(chi): the paper's starred d*, U* as a function
    t = re.sub(r"(\w)\*(?![\w(*])", r"\1^*", t)          # d*, U*: a starred symbol
    t = re.sub(r"(?<!\^)\*", r"\\,", t)                 # a product (not the star of d^*)
    t = _E_NUM.sub(lambda m: rf"{m.group(1)}\times10^{{{int(m.group(2))}}}", t)
    t = re.sub(r"(\w)~", r"\\tilde{\1}", t)
    t = re.sub(r"_inf\b", r"_\\infty", t)
    t = re.sub(r"\boo\b", r"\\infty", t)
    t = _FUNC_RE.sub(lambda m: (r"\operatorname{%s}(" % m.group(1)) if m.group(1) in ("sqrt", "Abs")
                     else "\\" + m.group(1) + "(", t)
    t = _GREEK_RE.sub(lambda m: "\\" + ("varphi" if m.group(1) == "phi" else m.group(1)) + " ", t)
    t = re.sub(r"_([A-Za-z]{2,})", r"_{\\mathrm{\1}}", t)
    return t.replace("|", r"\vert ").replace("%", r"\%").replace("#", r"\#")


def _mathy(core: str) -> bool:
    if _CODE.fullmatch(core) and not _GREEK_RE.match(core) and max(map(len, core.split("_"))) >= 4:
        return False
    return bool(_MATHY.search(core))


def _prose_part(text: str) -> str:
    """Text without $math$: tokens of ASCII mathematics become inline math, code names become code."""
    out, pieces = [], re.split(r"(\s+)", text)
    i = 0
    while i < len(pieces):
        tok = pieces[i]
        m = re.fullmatch(r"([(\"']*)(.*?)([),.;:\"']*)", tok, re.S)
        lead, core, trail = m.groups() if m else ("", tok, "")
        if core and _CODE.fullmatch(core) and not _GREEK_RE.match(core) and max(map(len, core.split("_"))) >= 4:
            out.append(f"{lead}`{core}`{trail}")
        elif core and _mathy(core):
            span = core
            # keep braces balanced inside one math span: absorb the following tokens until they close
            while span.count("{") > span.count("}") and i + 2 < len(pieces):
                span += pieces[i + 1] + pieces[i + 2]
                i += 2
                m2 = re.fullmatch(r"(.*?)([),.;:\"']*)", span, re.S)
                span, trail = m2.groups()
            # closing parentheses the span opened belong to it, not to the prose: cos(4*pi*d*)
            while trail.startswith(")") and span.count("(") > span.count(")"):
                span, trail = span + ")", trail[1:]
            while lead.endswith("(") and lead.count("(") and span.count(")") > span.count("("):
                span, lead = "(" + span, lead[:-1]
            out.append(f"{lead}${_to_tex(span)}${trail}")
        else:
            out.append(tok.replace("*", r"\*").replace("_", r"\_"))
        i += 1
    return "".join(out)


def plain(text: str) -> str:
    """Plain text with optional $math$ for Markdown, its ASCII mathematics typeset (the prose shows no ``pi*rho``,
    no ``gamma``, no ``1e-03``): Greek names, products, powers, functions and e-notation become inline math,
    package names become code."""
    parts = text.split("$")
    return "".join(_inline_or_display(p) if i % 2 else _prose_part(p) for i, p in enumerate(parts))


LONG_INLINE = 60   # visible characters of an inline formula beyond which it is set on its own line


def _inline_or_display(tex: str) -> str:
    """``$tex$``, or a display formula when it is too long for a line (MathJax does not break
    inline math, so a long ``$...$`` would run out of the column)."""
    visible = re.sub(r"\\[A-Za-z]+", "x", tex)          # a command prints about one glyph
    visible = re.sub(r"[{}^_\s]", "", visible)
    if len(visible) > LONG_INLINE and "|" not in tex:
        return f"\n\n$${broken(tex)}$$\n\n"          # broken over aligned rows where it is wider than the column
    return f"${tex}$"


def errata_link(check, text=None) -> str:
    return f'<a href="errata.html#{anchor(check)}">{text or check.key}</a>'


def severity_legend() -> str:
    """Markdown list: each severity, its meaning and the report word it maps to."""
    return "\n".join(f"- **{s}** ({SEVERITY_MEANING[s]}): *{REPORT[s]}* in the reproduction report"
                      for s in SEVERITIES)


def report_legend() -> str:
    """Markdown list: each report word, its meaning and the severities it collects."""
    out = []
    for r in REPORT_STATUSES:
        sev = [s for s in SEVERITIES if REPORT[s] == r]
        out.append(f"- **{r}**: {REPORT_MEANING[r]}" + (f" (checks: {', '.join(sev)})" if sev else
                                                         " (figures only)"))
    return "\n".join(out)


def verdict_counts(checks) -> str:
    """The one sentence of counts printed by the index, the errata and the reproduction report."""
    sev = {s: sum(c.verdict == s for c in checks) for s in SEVERITIES}
    rep = {r: sum(report_status(c) == r for c in checks) for r in STATUS_ORDER[::-1]}
    return (f"{len(checks)} checks: " + ", ".join(f"{sev[s]} {s}" for s in SEVERITIES)
            + "; reproduction report: " + ", ".join(f"{rep[r]} {r}" for r in rep) + ".")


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


def prose_math(tex: str) -> str:
    r"""MyST prose for a TeX statement that mixes formulas and words (``\text{...}``).

    MathJax cannot break a formula across lines, so one long ``$...$`` would run out of the
    column; the statement is split at its top-level ``\text{...}`` pieces into formulas and
    plain words: ``a<b\text{ for }d>0`` becomes ``$a<b$ for $d>0$``.
    """
    out, math, i, depth = [], [], 0, 0

    def flush():
        chunk = re.sub(r"^(?:\\[ ,;:!]|\\q?quad\b|\s)+|(?:\\[ ,;:!]|\\q?quad\b|\s)+$", "", "".join(math))
        math.clear()
        if chunk:
            out.append(_inline_or_display(chunk))

    while i < len(tex):
        if depth == 0 and tex.startswith("\\text{", i):
            j, d = i + len("\\text{"), 1
            while j < len(tex) and d:
                d += {"{": 1, "}": -1}.get(tex[j], 0)
                j += 1
            flush()
            out.append(tex[i + len("\\text{"):j - 1])
            i = j
            continue
        ch = tex[i]
        if ch == "\\" and i + 1 < len(tex):
            math.append(tex[i:i + 2])
            i += 2
            continue
        depth += {"{": 1, "}": -1}.get(ch, 0)
        math.append(ch)
        i += 1
    flush()
    # words on one line; a display formula keeps the blank lines that make it a display
    return " ".join(piece if piece.startswith("\n\n$$") else " ".join(piece.split())
                    for piece in out if piece.strip())
