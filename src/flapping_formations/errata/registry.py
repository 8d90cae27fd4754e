r"""The registry of checked claims: one small function per printed formula or statement.

A claim is registered with :func:`claim`, which records its key, where the paper states it
(section, equation or figure), the chapter that shows it, the printed statement and the
independent route that decides it.  The registered function computes the evidence and
returns a :class:`Finding`: a severity on the scale ``SEVERITIES``, one sentence of why,
the evidence with numbers, and the corrected form when the printed one is wrong.  Every
verdict is computed; nothing here is written in by hand except the printed claims, which
are transcriptions kept only to be checked.

Severities (the one vocabulary of the book's index, errata and reproduction report):

``agrees``
    the printed form is what the model gives.
``substantive error``
    a formula or number that changes a result (a reader who uses it gets a different answer).
``typo``
    a typo that does not propagate: wrong as printed, but the paper's later results were
    obtained with the right form.
``imprecise wording``
    a statement that is loose rather than wrong: true under one reading, not under another.
``notation``
    a symbol that stands for something else than it does elsewhere (e.g. ``d`` for
    :math:`\tilde d` at the order kept); no formula or result changes.

The reproduction report (ReScience style) maps them onto its words with ``REPORT``:
``agrees`` is *reproduced*; a typo, an imprecise wording or a notation slip is *corrected*
(the book states the right form and the paper's result stands); a substantive error
*differs* (the reproduction gets a different result than the printed one).  Figures beyond
the paper are *extended*.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["Check", "Claim", "Finding", "CONSEQUENCES", "SEVERITIES", "SEVERITY_MEANING", "REPORT", "REPORT_STATUSES",
           "claim", "registry", "run", "all_checks", "PARTS"]

SEVERITIES = ("agrees", "substantive error", "typo", "imprecise wording", "notation")
SEVERITY_MEANING = {
    "agrees": "the printed form is what the model gives",
    "substantive error": "a formula or number that changes a result",
    "typo": "a typo that does not propagate: the paper's later results use the right form",
    "imprecise wording": "a loose statement, true under one reading and not under another",
    "notation": "a symbol used for something else than elsewhere; no formula or result changes",
}
REPORT_STATUSES = ("reproduced", "corrected", "differs", "extended")
REPORT = {"agrees": "reproduced", "typo": "corrected", "imprecise wording": "corrected", "notation": "corrected",
          "substantive error": "differs"}
# The headline erratum and what follows from it (keys): the printed mean stiffness p0 of the Hill
# equation has the wrong sign; the criterion S is p0 without its positive factor, and the colours of
# Fig. 5a and the rule of the conclusions restate S.
CONSEQUENCES = {"hill-p0": ("criterion-S", "fig5a-colours", "criterion-conclusions")}
PARTS = ("parameters", "solo", "separation", "stability", "equilibria", "formulations")


@dataclass(frozen=True)
class Finding:
    """What a claim's function computes: severity, why (one sentence), evidence, correction."""

    verdict: str
    why: str
    evidence: str
    corrected: str = ""
    numbers: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.verdict not in SEVERITIES:
            raise ValueError(f"verdict must be one of {SEVERITIES}; got {self.verdict!r}")
        if not self.why or not self.evidence:
            raise ValueError("a finding needs a sentence of why and the evidence")


@dataclass(frozen=True)
class Check:
    """One printed formula or claim, with its verdict and the evidence for it.

    Attributes
    ----------
    key : str
        Stable identifier (used by the index page, the report and the tests).
    where : str
        Where the paper states it (section, equation or figure label).
    claim : str
        The printed formula or statement (LaTeX allowed, inside ``$...$``).
    verdict : str
        One of ``SEVERITIES``.
    why : str
        One sentence: why this severity.
    route : str
        The independent route that decided it (a derivation, a numerical method).
    corrected : str
        The derived form (LaTeX), or an empty string when it agrees.
    evidence : str
        Symbolic and numerical evidence, in words with numbers.
    chapter : str
        Book chapter that shows it.
    numbers : dict
        Key numbers of the evidence (read by the tests).
    """

    key: str
    where: str
    claim: str
    verdict: str
    corrected: str = ""
    evidence: str = ""
    chapter: str = ""
    numbers: dict = field(default_factory=dict)
    why: str = ""
    route: str = ""

    def __post_init__(self):
        if self.verdict not in SEVERITIES:
            raise ValueError(f"verdict must be one of {SEVERITIES}; got {self.verdict!r}")

    @property
    def report(self) -> str:
        """The reproduction report's word for this check (see ``REPORT``)."""
        return REPORT[self.verdict]


@dataclass(frozen=True)
class Claim:
    """A registered claim: its metadata and the function that decides it."""

    key: str
    where: str
    chapter: str
    claim: str
    route: str
    part: str
    func: Callable[[], Finding]

    def run(self) -> Check:
        """Compute the finding and return the full record."""
        f = self.func()
        if not isinstance(f, Finding):
            raise TypeError(f"claim {self.key!r} returned {type(f).__name__}, not a Finding")
        return Check(key=self.key, where=self.where, claim=self.claim, verdict=f.verdict, corrected=f.corrected,
                     evidence=f.evidence, chapter=self.chapter, numbers=dict(f.numbers), why=f.why, route=self.route)

    def __repr__(self):
        return f"Claim({self.key!r}, where={self.where!r}, chapter={self.chapter!r})"


_CLAIMS: dict[str, Claim] = {}


def claim(key: str, *, where: str, chapter: str, claim: str, route: str):
    """Register the decorated zero-argument function as the check of one printed claim."""
    def register(func):
        if key in _CLAIMS and _CLAIMS[key].func.__qualname__ != func.__qualname__:
            raise ValueError(f"claim key {key!r} is registered twice")
        part = func.__module__.rsplit(".", 1)[-1]
        _CLAIMS[key] = Claim(key=key, where=where, chapter=chapter, claim=claim, route=route, part=part, func=func)
        func.claim = _CLAIMS[key]
        return func
    return register


def _load(parts):
    for p in parts:
        if p not in PARTS:
            raise ValueError(f"parts must be among {PARTS}; got {p!r}")
        importlib.import_module(f"{__package__}.{p}")


def registry(parts=None) -> dict[str, Claim]:
    """The registered claims of every part (or of the named ``parts``), in the paper's order of parts."""
    if parts is None:
        parts = PARTS
    elif isinstance(parts, (str, bytes)) or not isinstance(parts, (list, tuple)) or \
            not all(isinstance(p, str) and p in PARTS for p in parts):
        raise ValueError(f"parts must be among {PARTS} (a list of them, or None for all); got {parts!r}")
    parts = tuple(parts or PARTS)
    _load(parts)
    return {k: c for p in parts for k, c in _CLAIMS.items() if c.part == p}


def run(key: str) -> Check:
    """Run the one claim called ``key`` alone."""
    reg = registry()
    if key not in reg:
        raise ValueError(f"key must be a registered claim; got {key!r} (known: {len(reg)} keys, e.g. {next(iter(reg))!r})")
    return reg[key].run()


def all_checks(parts=None) -> list[Check]:
    """Run every registered claim (or those of the named ``parts``) and return the records."""
    return [c.run() for c in registry(parts).values()]
