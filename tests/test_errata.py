"""The errata verdicts, all of them: a change in derivation or numerics that alters one must fail here.

Every registered claim runs once (module fixture); the expected severity of each is listed below with,
for the non-agreeing ones, the reason the severity was decided that way by the claim's own test.
"""

import pytest
import sympy as sp

import flapping_formations.errata as er
from flapping_formations.errata import all_checks
from flapping_formations.symbolic import separation as sym_sep

NOT_AGREEING = {
    # substantive errors: the printed criterion selects the Floquet-unstable sign
    "hill-p0": "substantive error", "criterion-S": "substantive error", "criterion-conclusions": "substantive error",
    "fig5a-colours": "substantive error",
    # typos that do not propagate: a downstream printed result is computed with the right form
    "table-Re_f": "typo", "table-speed-range": "typo", "R": "typo", "X1-inverse": "typo", "V1_n": "typo",
    "hill-forcing": "typo", "hill-p": "typo", "V2-main-text": "typo",
    # imprecise wording
    "norm-0.6": "imprecise wording", "equilibrium-phase-lag": "imprecise wording",
    # notation
    "abs_J_n_sq": "notation", "V0_n_out_chi_inf": "notation", "transfer-factor": "notation",
    "perturbation-sign": "notation", "B2-thrust": "notation",
}


@pytest.fixture(scope="module")
def checks():
    return {c.key: c for c in all_checks()}


def test_every_verdict(checks):
    got = {k: c.verdict for k, c in checks.items() if c.verdict != "agrees"}
    assert got == NOT_AGREEING
    assert len(checks) == 62


def test_every_check_says_why_and_how(checks):
    for c in checks.values():
        assert c.why and c.route and c.evidence and c.where and c.chapter, c.key
        assert c.report == er.REPORT[c.verdict]
        if c.verdict != "agrees":
            assert c.corrected, c.key


def test_registry_metadata():
    reg = er.registry()
    assert list(reg) == [c.key for p in er.PARTS for c in reg.values() if c.part == p]
    assert {c.part for c in reg.values()} == set(er.PARTS)
    for c in reg.values():
        assert c.where and c.chapter and c.claim and c.route, c
        assert c.func.claim is c


def test_a_claim_runs_alone():
    c = er.run("gamma-definition")
    assert (c.key, c.verdict, c.chapter) == ("gamma-definition", "agrees", "model")


def test_bad_input():
    with pytest.raises(ValueError, match="key must be a registered claim"):
        er.run("no-such-claim")
    with pytest.raises(ValueError, match="parts must be among"):
        er.all_checks(["optics"])
    with pytest.raises(ValueError, match="verdict must be one of"):
        er.Finding("differs", why="x", evidence="y")
    with pytest.raises(ValueError, match="why and the evidence"):
        er.Finding("agrees", why="", evidence="y")
    with pytest.raises(ValueError, match="verdict must be one of"):
        er.Check(key="k", where="w", claim="c", verdict="wrong")
    with pytest.raises(ValueError, match="points must be"):
        er.is_zero(sp.Symbol("x"), points=0)
    with pytest.raises(ValueError, match="undefined functions"):
        er.is_zero(sp.Function("f")(sp.Symbol("x")) - 1)
    with pytest.raises(ValueError, match="registered twice"):
        er.claim("R", where="w", chapter="c", claim="c", route="r")(lambda: None)


def test_zero_test_routes():
    x, y = sp.symbols("x y", real=True)
    proved = er.is_zero(sp.sin(x + y) - sp.sin(x) * sp.cos(y) - sp.cos(x) * sp.sin(y))
    assert proved and proved.route == "symbolic"
    sampled = er.is_zero(sp.sin(x + y) - sp.sin(x) * sp.cos(y) - sp.cos(x) * sp.sin(y), symbolic=False)
    assert sampled and sampled.route == "random points" and sampled.worst < 1e-12
    wrong = er.is_zero(sp.sin(2 * x) - 2 * sp.sin(x), relative_to=sp.sin(2 * x))
    assert not wrong and wrong.worst > 0.01
    # the d -> d~ reading: a form that is right only once d means d~
    lo = sym_sep.leading_order()
    assert er.is_zero(1.01 * lo["J_inf"] - lo["J_inf"], relative_to=lo["J_inf"]).zero is False
    form = lo["J_inf"].subs(sym_sep.dt, sp.Symbol("d", positive=True))
    assert not er.is_zero(form - lo["J_inf"], relative_to=lo["J_inf"])
    assert er.is_zero(form - lo["J_inf"], subs={sp.Symbol("d", positive=True): sym_sep.dt})


def test_R_numerics_side_with_derivation(checks):
    n = checks["R"].numbers
    assert abs(n["R_num"] - n["R_derived"]) < 1e-3 * n["R_derived"]
    assert abs(n["R_num"] - n["R_printed"]) > 0.5 * n["R_derived"]


def test_inverse_numerics_side_with_derivation(checks):
    n = checks["X1-inverse"].numbers
    assert n["err_derived"] < 0.1 * n["err_printed"]


def test_stability_numbers(checks):
    assert checks["criterion-S"].numbers["0.05"]["derived"] == 1.0
    assert checks["criterion-S"].numbers["0.05"]["printed"] == 0.0
    assert abs(checks["equilibrium-d-star"].numbers["d_star"] - 1.227) < 5e-4


def test_formulations_numbers(checks):
    assert checks["formulations_equivalent"].numbers["max_gap_difference"] < 1e-9
    assert checks["formulations_tn_equation"].numbers["max_tn_difference"] < 1e-9


def test_counts_sentence_matches_a_direct_count(checks):
    from flapping_formations.errata import pages
    text = pages.verdict_counts(list(checks.values()))
    for s in er.SEVERITIES:
        assert f"{sum(c.verdict == s for c in checks.values())} {s}" in text
    n_corr = sum(er.REPORT[c.verdict] == "corrected" for c in checks.values())
    assert f"{n_corr} corrected" in text
    assert n_corr == sum(v in ("typo", "imprecise wording", "notation") for v in NOT_AGREEING.values())


# computer notation that a check's text must not show (outside its $...$ maths): booleans, ASCII
# powers, products and functions, arrows, Greek names spelled out, e-notation, Python complex numbers
PROGRAM_TEXT = __import__("re").compile(
    r"\b(?:True|False)\b|\*\*|\w\*\w|->|<~|>~|\+-|\b(?:sqrt|exp|cos|sin|Abs)\(|\b(?:gamma|chi|sigma|epsilon|zeta|pi)\b"
    r"|(?<![\w.])\d+(?:\.\d+)?e[-+]?\d+\b|\d[+-]\d+(?:\.\d+)?j\b|\w_\(|\boo\b|d~")


def _prose(text):
    return "".join(p for i, p in enumerate(text.split("$")) if i % 2 == 0).replace("`", " ")


def test_texts_are_mathematics_not_program_output(checks):
    bad = {}
    for c in checks.values():
        for field in ("claim", "why", "route", "evidence", "where"):
            text = getattr(c, field)
            assert text.count("$") % 2 == 0, (c.key, field, text)
            # code names in backticks are identifiers, not prose
            found = PROGRAM_TEXT.findall(__import__("re").sub(r"`[^`]*`", " ", _prose(text)))
            if found:
                bad[(c.key, field)] = found
    assert not bad, bad


def test_headline_counts_the_sign_of_p0_once_with_its_consequences(checks):
    source, follows = er.headline(list(checks.values()))
    assert source.key == "hill-p0" and [c.key for c in follows] == list(er.CONSEQUENCES["hill-p0"])
    assert {source.key, *(c.key for c in follows)} == {k for k, v in NOT_AGREEING.items() if v == "substantive error"}
    assert er.headline([c for c in checks.values() if c.verdict == "agrees"]) is None


def test_numbers_in_prose():
    assert er.num(1.24e-3, ".2e") == r"$1.24\times10^{-3}$"
    assert er.num(0.0, ".0e") == "$0$" and er.num(1e-9, ".0e") == "$10^{-9}$"
    assert er.num(0.5, ".2f") == "$0.50$" and er.num(3.0, ".1e", dollars=False) == "3.0"
    assert er.cnum(-0.44823 + 0.149941j) == r"$-0.4482+0.1499\,i$"
    assert er.cnum(1 - 2j, 1) == r"$1.0-2.0\,i$"
    assert er.nums([1, 2], ".0f") == "$1$, $2$"
    assert er.tex(sp.Symbol("x") ** 2) == "$x^{2}$"
