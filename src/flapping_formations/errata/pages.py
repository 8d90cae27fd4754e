"""The generated parts of the errata and index pages: the entries, lists and tables written from the checks.

The book's pages cite the paper by its own numbers and link entries by anchors; both come from the
book's tooling (``book/_tools/figindex.py``), which this layer does not import: an :class:`Entries`
is made with those functions (``cite``, ``math``, ``anchor``) and the pages' chapter names, and
writes Markdown from :class:`~flapping_formations.errata.registry.Check` records.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from .prose import LONG_INLINE, inline_or_display, prose_math
from .registry import REPORT, REPORT_STATUSES, SEVERITIES, SEVERITY_MEANING

__all__ = ["Entries", "LONG_INLINE", "severity_list", "counts", "other_errors", "findings", "anchor", "errata_link",
           "severity_legend", "report_legend", "verdict_counts", "STATUS_ORDER", "ERRATA_SECTION", "REPORT_MEANING"]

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


def anchor(check) -> str:
    """HTML id of the check's entry on the errata page."""
    return "check-" + re.sub(r"[^A-Za-z0-9_-]", "-", check.key)


def errata_link(check, text=None) -> str:
    """A link to the check's entry on the errata page (``text``, else the check's key)."""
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
        out.append(f"- **{r}**: {REPORT_MEANING[r]}" + (f" (checks: {', '.join(sev)})" if sev else " (figures only)"))
    return "\n".join(out)


def verdict_counts(checks) -> str:
    """The one sentence of counts printed by the index, the errata and the reproduction report."""
    sev = {s: sum(c.verdict == s for c in checks) for s in SEVERITIES}
    rep = {r: sum(REPORT[c.verdict] == r for c in checks) for r in STATUS_ORDER[::-1]}
    return (f"{len(checks)} checks: " + ", ".join(f"{sev[s]} {s}" for s in SEVERITIES)
            + "; reproduction report: " + ", ".join(f"{rep[r]} {r}" for r in rep) + ".")


def _upper(text: str) -> str:
    return text[:1].upper() + text[1:]


def _md(text: str):
    from IPython.display import Markdown
    return Markdown(text)


@dataclass(frozen=True)
class Entries:
    """Writes the errata entries of checks.

    Attributes
    ----------
    cite : callable
        Text -> text with the paper's label names replaced by the paper's numbers.
    math : callable
        A TeX corrected form (words in ``\\text{...}``) -> Markdown (default :func:`.prose.prose_math`).
    anchor : callable
        Check -> the id of its entry (default :func:`anchor`).
    chapters : frozenset of str
        The book's pages: a check's chapter among them is linked, any other is named.
    """

    cite: object
    math: object = None
    anchor: object = None
    chapters: frozenset = field(default_factory=frozenset)

    def __post_init__(self):
        for name, default in (("math", prose_math), ("anchor", anchor)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)

    def prose(self, text: str) -> str:
        """A check's text (Markdown with ``$TeX$``) with the paper's numbers; a formula too long for a line is
        displayed, broken over aligned rows where it is wider than the column (:func:`.prose.broken`)."""
        parts = self.cite(text).split("$")
        return "".join(inline_or_display(p) if i % 2 else p for i, p in enumerate(parts))

    def formula(self, tex: str) -> str:
        """A corrected form: TeX (words in ``\\text{...}``) or Markdown with ``$TeX$``."""
        return self.prose(tex) if "$" in tex else self.math(self.cite(tex))

    def shown_in(self, c) -> str:
        """Where the check is shown: a link to its chapter, or the chapter's name."""
        return f"{{doc}}`{c.chapter}`" if c.chapter in self.chapters else f"chapter `{c.chapter}`"

    def block(self, c) -> str:
        """The entry of one check: heading, printed form, verdict, correct form, evidence, key."""
        out = [f'<span id="{self.anchor(c)}"></span>', "", f"### {_upper(self.cite(c.where))}", "",
               f"**Printed:** {self.prose(c.claim)}", "", f"**Verdict:** *{c.verdict}*: {self.prose(c.why)}.", ""]
        if c.corrected:
            out += [f"**Correct form:** {self.formula(c.corrected)}", ""]
        out += [f"**Evidence:** {self.prose(c.evidence)} *Decided by* {self.prose(c.route)}.", "",
                f"Check `{c.key}`, shown in {self.shown_in(c)}.", ""]
        return "\n".join(out)

    def section(self, checks, severity: str):
        """The entries of every check of ``severity`` (Markdown), or "None."."""
        if severity not in SEVERITIES:
            raise ValueError(f"severity must be one of {SEVERITIES}; got {severity!r}")
        return _md("\n".join(self.block(c) for c in checks if c.verdict == severity) or "None.")

    def agreeing(self, checks):
        """The checks that agree, one list item each (Markdown)."""
        items = [f'- <span id="{self.anchor(c)}"></span>**{_upper(self.cite(c.where))}** ({self.shown_in(c)}): '
                 f"{self.prose(c.claim)}  \n  *Agrees:* {self.prose(c.why)}. *Evidence:* {self.prose(c.evidence)} "
                 f"*Decided by* {self.prose(c.route)}. Check `{c.key}`."
                 for c in checks if c.verdict == "agrees"]
        return _md("\n".join(items))

    def consequences(self, follows):
        """The headline erratum's consequences, one list item each, linked to their entries (Markdown)."""
        return _md("\n".join(f'- {self.cite(c.where)}: {self.prose(c.why)} (<a href="#{self.anchor(c)}">entry</a>)'
                              for c in follows))


def severity_list():
    """The five severities with their meaning, one list item each (Markdown)."""
    return _md("\n".join(f"- **{s}**: {SEVERITY_MEANING[s]}" for s in SEVERITIES))


def counts(checks) -> dict:
    """Number of checks of each severity, in the order of ``SEVERITIES``."""
    return {s: sum(c.verdict == s for c in checks) for s in SEVERITIES}


def other_errors(checks, head) -> int:
    """Substantive errors among ``checks`` outside the headline erratum ``head`` (``(source, consequences)``)."""
    group = {head[0].key} | {c.key for c in head[1]}
    return sum(c.verdict == "substantive error" and c.key not in group for c in checks)


_NOUN = {"substantive error": "other substantive error", "typo": "typo",
         "imprecise wording": "imprecisely worded statement", "notation": "notation slip"}


def findings(checks, paper_rows, *, cite, link):
    r"""The landing page's "What was found": the headline erratum with its consequences, then what reproduces.

    ``paper_rows`` are the rows of the paper's figures (each a dict with its ``status``), ``cite`` puts the
    paper's numbers into a text and ``link(check, text)`` links a check's errata entry.  Returns Markdown.
    """
    from . import headline

    head = headline(checks)
    by = {c.key: c for c in checks}
    rebuilt = sum(r["status"] != "not yet rebuilt" for r in paper_rows)
    group = set() if head is None else {head[0].key} | {c.key for c in head[1]}
    rest = [c for c in checks if c.verdict != "agrees" and c.key not in group]
    minor = [(sum(c.verdict == s for c in rest), _NOUN[s]) for s in _NOUN]
    words = [f"{n} {w}{'s' if n != 1 else ''}" for n, w in minor if n]
    minor_text = ", ".join(words[:-1]) + (" and " if len(words) > 1 else "") + (words[-1] if words else "")
    n_agree = sum(c.verdict == "agrees" for c in checks)
    out = []
    if head is not None:
        source, follows = head
        small = by["criterion-S"].numbers.get("0.05") if "criterion-S" in by else None
        where = (f"at {100 * (1 - small['printed']):.0f}% of the points of a $(d,\\chi)$ grid at $\\gamma=0.05$"
                 if small else "at small $\\gamma$")
        appendix = "appendix-d-sweep" in by and by["appendix-d-sweep"].verdict == "agrees"
        out.append(
            "**The stability rule is printed with the wrong sign.** The small-$\\gamma$ criterion "
            "$S(\\sigma_2,d,\\chi)$, which tells a follower which way to flap, comes from the mean stiffness $p_0$ of a "
            "Hill equation, and the paper prints $p_0$, and with it $S$, with the opposite sign. Taken as printed, the "
            "rule picks the *unstable* sign of the follower's flapping; the Floquet multipliers of the exact "
            f"linearisation pick the other sign {where} ({{doc}}`stability`). The reversed sign reaches:\n\n"
            + "\n".join(f'- {_upper(cite(c.where))}: {c.why} ({link(c, "entry")})' for c in follows)
            + "\n\nThis is one error with its consequences, counted once. "
            + ("The paper's own numerical appendix (in phase stable for $d\\le0.4$, out of phase beyond, at $\\chi=1$) "
               "agrees with the corrected rule $\\sigma_2[\\cos2\\pi d+2\\pi\\chi\\sin2\\pi d]>0$." if appendix else
               "The corrected rule is $\\sigma_2[\\cos2\\pi d+2\\pi\\chi\\sin2\\pi d]>0$."))
    out.append(
        f"**Everything else reproduces.** {rebuilt} of the paper's {len(paper_rows)} figures are rebuilt from the "
        f"equations alone, and {n_agree} of the {len(checks)} checked formulas and numerical claims agree with an "
        "independent derivation or computation. "
        + (f"The remaining {minor_text} " + ("change no result of the paper: a factor or a symbol that the later formulas "
           "already use correctly, or a statement that holds under one reading only. " if not minor[0][0] else
           "are listed with their consequences. ") if minor_text else "")
        + "Each is in the {doc}`errata <errata>` with its evidence.")
    return _md("\n\n".join(out))
