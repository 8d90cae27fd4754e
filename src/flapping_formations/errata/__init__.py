"""The paper's printed formulas and numerical claims, each checked against derivation and numerics.

Each submodule covers one part of the paper and provides ``checks()``, returning a list of
:class:`Check` records whose verdicts are *computed* (symbolic comparison with the
derived form, numerical comparison with the solvers), never written in by hand.  The
printed forms here are transcriptions of the paper's claims, kept only to be checked;
no numerics use them.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

__all__ = ["Check", "all_checks", "VERDICTS"]

VERDICTS = ("agrees", "differs", "notation")
_SUBMODULES = ("parameters", "solo", "separation", "stability", "equilibria", "formulations")


@dataclass(frozen=True)
class Check:
    """One printed formula or claim, with its verdict and the evidence for it.

    Attributes
    ----------
    key : str
        Stable identifier (used by the index page and the tests).
    where : str
        Where the paper states it (section or equation label).
    claim : str
        The printed formula or statement (LaTeX allowed, inside ``$...$``).
    verdict : str
        ``'agrees'``, ``'differs'`` (a real discrepancy: the corrected form is given) or
        ``'notation'`` (a harmless slip, e.g. ``d`` for ``\\tilde d`` at the order kept).
    corrected : str
        The derived form (LaTeX), or an empty string when it agrees.
    evidence : str
        Symbolic and numerical evidence, in words with numbers.
    chapter : str
        Book chapter that shows it.
    """

    key: str
    where: str
    claim: str
    verdict: str
    corrected: str = ""
    evidence: str = ""
    chapter: str = ""
    numbers: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}; got {self.verdict!r}")


def all_checks(parts=None) -> list[Check]:
    """Run the checks of every part (or of the named ``parts``) and return the records."""
    out = []
    for mod in parts or _SUBMODULES:
        try:
            m = importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{mod}":
                continue
            raise
        out.extend(m.checks())
    return out
