"""The paper's printed formulas and numerical claims, each checked against derivation and numerics.

One small registered function per checked claim (:mod:`.registry`), in one submodule per part
of the paper (``parameters``, ``solo``, ``separation``, ``stability``, ``equilibria``,
``formulations``).  Each is registered with its key, where the paper states it and the chapter
that shows it, and can be run alone (:func:`run`); :func:`all_checks` runs them all.  Verdicts
are *computed* (symbolic comparison with the derived form through the one zero test
``compare.is_zero``, numerical comparison with the solvers) on the severity scale
``SEVERITIES``, never written in by hand.  The printed forms here are transcriptions of
the paper's claims, kept only to be checked; no numerics use them.
"""

from __future__ import annotations

from .compare import ZeroTest, is_zero
from .prose import cnum, num, nums, tex
from .registry import CONSEQUENCES, PARTS, REPORT, REPORT_STATUSES, SEVERITIES, SEVERITY_MEANING, Check, Claim, Finding, all_checks, claim, registry, run

VERDICTS = SEVERITIES

__all__ = ["Check", "Claim", "Finding", "SEVERITIES", "SEVERITY_MEANING", "VERDICTS", "REPORT", "REPORT_STATUSES",
           "PARTS", "claim", "registry", "run", "all_checks", "is_zero", "ZeroTest", "CONSEQUENCES", "headline",
           "num", "nums", "cnum", "tex"]


def headline(checks):
    """The headline erratum and its consequences among ``checks``: ``(source, [consequences])``, or ``None``.

    The source is a check of ``CONSEQUENCES`` that does not agree; its consequences are the
    listed checks that do not agree either, in the listed order.
    """
    by = {c.key: c for c in checks}
    for key, follows in CONSEQUENCES.items():
        if key in by and by[key].verdict != "agrees":
            return by[key], [by[k] for k in follows if k in by and by[k].verdict != "agrees"]
    return None
