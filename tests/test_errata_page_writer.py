"""The errata and index pages' generated parts (errata.pages) from hand-made check records."""

import pytest

from flapping_formations.errata import Check, SEVERITIES, pages


def _checks():
    return [Check("hill-p0", "eq:p0", "$p_0=-x$", "substantive error", corrected="p_0=x", evidence="derived.",
                  chapter="stability", why="the sign is reversed", route="SymPy"),
            Check("criterion-S", "eq:S", "$S$", "substantive error", chapter="stability", why="inherits the sign",
                  route="Floquet", evidence="map."),
            Check("mean-speed", "eq:U", "$\\bar U=1+C$", "agrees", chapter="solo-flyer", why="it does", route="numerics",
                  evidence="orbit."),
            Check("gamma-typo", "sec:model", "$\\gamma$", "typo", chapter="nowhere", why="a factor 2", route="SymPy",
                  evidence="derived.")]


def _entries():
    return pages.Entries(cite=lambda t: t.replace("eq:", "Eq. "), math=lambda t: f"${t}$", anchor=lambda c: f"e-{c.key}",
                         chapters=frozenset({"stability", "solo-flyer"}))


def test_entries_link_known_chapters_and_cite_the_paper():
    e, checks = _entries(), _checks()
    text = e.section(checks, "substantive error").data
    assert text.count("### ") == 2 and "### Eq. p0" in text and '<span id="e-hill-p0"></span>' in text
    assert "**Correct form:** $p_0=x$" in text and "shown in {doc}`stability`" in text
    assert "shown in chapter `nowhere`" in e.section(checks, "typo").data
    assert e.section(checks, "notation").data == "None."
    agree = e.agreeing(checks).data
    assert agree.startswith('- <span id="e-mean-speed"></span>**Eq. U** ({doc}`solo-flyer`)') and "Check `mean-speed`." in agree
    with pytest.raises(ValueError, match="severity must be one of"):
        e.section(checks, "wrong")


def test_a_long_formula_is_displayed_and_a_short_one_stays_inline():
    e = _entries()
    assert e.prose("short $x+y$ here") == "short $x+y$ here"
    long = "a" * (pages.LONG_INLINE + 1)
    assert e.prose(f"long ${long}$ here") == f"long \n\n$${long}$$\n\n here"


def test_counts_and_the_headline_erratum():
    from flapping_formations.errata import headline
    checks = _checks()
    n = pages.counts(checks)
    assert list(n) == list(SEVERITIES) and sum(n.values()) == len(checks) and n["substantive error"] == 2
    head = headline(checks)
    assert pages.other_errors(checks, head) == 0           # criterion-S is the headline's consequence
    items = _entries().consequences(head[1]).data
    assert items == '- Eq. S: inherits the sign (<a href="#e-criterion-S">entry</a>)'
    text = pages.findings(checks, [{"status": "reproduced"}, {"status": "not yet rebuilt"}],
                          cite=lambda t: t, link=lambda c, t: f"[{t}](#{c.key})").data
    assert "**The stability rule is printed with the wrong sign.**" in text and "[entry](#criterion-S)" in text
    assert "1 of the paper's 2 figures are rebuilt" in text and "1 of the 4 checked formulas" in text
    assert "The remaining 1 typo change no result of the paper" in text
