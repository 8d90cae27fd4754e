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


LONG = (r"\frac1\gamma\dot U_2^{(1)}=-\sigma\frac4\chi e^{-d/\chi}\cos(2\pi t)[2\pi\chi\sin(2\pi(t-d))"
        r"+\cos(2\pi(t-d))]X_2^{(1)}-\frac32U_2^{(1)}")
PRODUCT = (r"V_n^{(1)}=-\frac{1}{2\pi(1+C)}\sum_{j=0}^{n-1}\sigma_{n-j}\sin(2\pi j\tilde d)"
           r"\cos(4\pi t+\varphi-2\pi j\tilde d)\sin(2\pi(t-j\tilde d))")


def _rows(aligned):
    """The rows of a broken formula, and the formula they spell out again without the layout marks."""
    import re
    m = re.fullmatch(r"\\begin\{aligned\}(.*)\\end\{aligned\}", aligned)
    assert m, aligned
    rows = m[1].split(r"\\&\quad")
    lhs, first = rows[0].split("&=", 1)
    rows = [first] + rows[1:]
    return lhs, rows, lhs + "=" + "".join(r.removeprefix(r"\times") for r in rows)


@pytest.mark.parametrize("tex, n_rows", [(LONG, 2), (PRODUCT, 2)])
def test_a_wide_formula_is_broken_over_aligned_rows_that_spell_it_again(tex, n_rows):
    from flapping_formations.errata.prose import broken, visible_length
    lhs, rows, again = _rows(broken(tex, 44))
    assert again == tex and len(rows) == n_rows
    assert visible_length(lhs + rows[0]) <= 44 and all(visible_length(r) <= 44 for r in rows[1:])
    # a break inside the product continues with a times sign; one at a sum with the sign itself
    assert rows[1].startswith(r"\times\cos") if tex is PRODUCT else rows[1].startswith("+")
    # brackets and parentheses are balanced over the rows, and no row breaks inside a brace or parenthesis
    for r in rows:
        assert r.count("{") == r.count("}") and r.count("(") == r.count(")")


def test_short_unbreakable_and_left_right_formulas_are_left_alone():
    from flapping_formations.errata.prose import broken
    assert broken("x=1", 44) == "x=1"
    assert broken("a" * 80, 44) == "a" * 80                              # nowhere to break
    lr = r"y=\left(" + "+".join("x_{%d}" % k for k in range(30)) + r"\right)"
    assert broken(lr, 44) == lr                                        # \left...\right cannot span rows
    with pytest.raises(ValueError, match="width"):
        broken("y=a+b", 0)


def test_the_errata_entries_display_a_wide_formula_broken():
    from flapping_formations.errata.prose import broken
    text = _entries().prose(f"printed ${LONG}$ as such")
    assert text == f"printed \n\n$${broken(LONG)}$$\n\n as such" and r"\begin{aligned}" in text
