"""Checks of the non-dimensionalisation and of the appendix parameter table."""

from __future__ import annotations

import math
from functools import lru_cache

import sympy as sp

from .compare import is_zero
from .prose import num
from .registry import Finding, claim
from ..model.parameters import DimensionalParameters
from ..symbolic import solo as sym

# The appendix table's printed values (claims to check), with the number of significant
# figures printed.
PRINTED_TABLE = {
    "chi": (1.25, 3),
    "M_star": (0.16, 2),
    "Re_f": (9430.0, 3),
    "Wo": (160.0, 2),
    "gamma": (1.3, 2),
    "U_star": (68.0, 2),   # quoted in the text: U* ~ 68 cm/s
}
SYMBOLIC = r"SymPy: the dimensional momentum balance brought to the form $\gamma(2V^2-U^{3/2})$"
TABLE = "arithmetic from the table's dimensional values (`DimensionalParameters`)"
# the table's symbols as TeX, and their units
SYMBOL = {"chi": r"\chi", "M_star": "M^*", "Re_f": r"\mathrm{Re}_f", "Wo": r"\mathrm{Wo}", "gamma": r"\gamma",
          "U_star": "U^*"}
UNIT = {"U_star": r"\ \mathrm{cm/s}"}


def _rounds_to(value: float, printed: float, sig: int) -> bool:
    if value == 0:
        return printed == 0
    digits = sig - int(math.floor(math.log10(abs(value)))) - 1
    return round(value, digits) == round(printed, digits)


@lru_cache(maxsize=1)
def _computed() -> dict:
    p = DimensionalParameters()
    return dict(chi=p.chi, M_star=p.M_star, Re_f=p.Re_f, Wo=p.Wo, gamma=p.gamma, U_star=p.U_star)


def _printed_gamma(s):
    return (s["s"] * (s["C_T"] * s["mu"] / s["f"]) ** sp.Rational(1, 3)
            * (sp.pi * s["C_D"] * s["A"] * s["rho"] * s["c"]) ** sp.Rational(2, 3) / (2 ** sp.Rational(4, 3) * s["M"]))


@claim("gamma-definition", where="eq. (dimensionlessGroups)", chapter="model", route=SYMBOLIC,
       claim=r"$\gamma = s(C_T\mu/f)^{1/3}(\pi C_D A\rho c)^{2/3}/(2^{4/3}M)$")
def gamma_definition() -> Finding:
    dim = sym.dimensional()
    printed = _printed_gamma(dim["symbols"])
    ratio = sp.simplify(dim["gamma"] / printed)
    ok = bool(is_zero(printed - dim["gamma"], relative_to=dim["gamma"]))
    return Finding("agrees" if ok else "substantive error",
                   why="the printed group is the coefficient the derivation gives" if ok else
                   r"$\gamma$ sets every dimensionless result",
                   corrected="" if ok else sp.latex(dim["gamma"]),
                   evidence=r"Matching the dimensional momentum balance to the form $\gamma(2V^2-U^{3/2})$ gives "
                            rf"{'the printed' if ok else 'another'} $\gamma$: the ratio of the derived to the printed "
                            rf"group is ${sp.latex(ratio)}$.")


@claim("gamma-groups", where="sec. Non-dimensionalisation; appendix table", chapter="model", route=SYMBOLIC,
       claim=r"$\gamma=(C_D^2C_T)^{1/3}\mathrm{Re}_f^{2/3}(\pi^5/2)^{1/3}/(\mathrm{Wo}^2M^*)$ with "
             r"$\mathrm{Re}_f=\rho Afc/\mu$")
def gamma_groups() -> Finding:
    dim = sym.dimensional()
    s = dim["symbols"]
    groups = ((s["C_D"] ** 2 * s["C_T"]) ** sp.Rational(1, 3) * dim["Re_f"] ** sp.Rational(2, 3)
              / (dim["Wo"] ** 2 * dim["M_star"]) * (sp.pi**5 / 2) ** sp.Rational(1, 3))
    ratio = sp.simplify(dim["gamma"] / groups)
    ok = bool(is_zero(groups - dim["gamma"], relative_to=dim["gamma"]))
    return Finding("agrees" if ok else "substantive error",
                   why="the grouped form is the definition rewritten" if ok else r"the grouped form is not $\gamma$",
                   evidence=rf"The ratio of the definition to the grouped form simplifies to ${sp.latex(ratio)}$.")


def _table_claim(name: str, printed: float, sig: int):
    @claim(f"table-{name}", where="appendix table (tab:ParameterValues)", chapter="model", route=TABLE,
           claim=f"${SYMBOL[name]}={printed:g}{UNIT.get(name, '')}$")
    def check() -> Finding:
        p = DimensionalParameters()
        value = _computed()[name]
        ok = _rounds_to(value, printed, sig)
        ev = (f"From the table's dimensional values ${SYMBOL[name]}={value:.6g}{UNIT.get(name, '')}$; the paper prints "
              f"${printed:g}$, to {sig} significant figures.")
        if ok:
            return Finding("agrees", why="the printed value is the computed one to the digits printed", evidence=ev,
                           numbers={"computed": value, "printed": printed})
        extra, why, severity = "", "", "substantive error"
        if name == "Re_f":
            alt = math.pi * value
            g_alt = p.gamma_from_groups * math.pi ** (2 / 3)
            # does the table's gamma inherit the printed Re_f?  Then it would be g_alt, not p.gamma.
            inherits = _rounds_to(g_alt, *PRINTED_TABLE["gamma"]) and not _rounds_to(p.gamma, *PRINTED_TABLE["gamma"])
            severity = "substantive error" if inherits else "typo"
            why = (r"the printed $\mathrm{Re}_f$ is $\pi$ times its printed definition, but the table's "
                   r"$\gamma=1.3$ is computed with the definition, so nothing downstream uses the printed number")
            extra = (rf" The printed value is $\pi\rho Afc/\mu={alt:.1f}$ (the flapping speed $\pi Af$ as "
                     rf"velocity scale), not the printed definition $\rho Afc/\mu={value:.1f}$; $\gamma$ computed "
                     rf"from $\mathrm{{Re}}_f={alt:.0f}$ with the printed formula would be ${g_alt:.3f}$ instead of "
                     rf"${p.gamma:.3f}$ (printed $1.3$).")
        return Finding(severity, why=why or "a table value that no computation reproduces", corrected=f"{SYMBOL[name]}={value:.4g}",
                       evidence=ev + extra, numbers={"computed": value, "printed": printed})
    return check


for _name, (_printed, _sig) in PRINTED_TABLE.items():
    _table_claim(_name, _printed, _sig)


@claim("table-speed-range", where="appendix table, row $U_n(t)$", chapter="model", route=TABLE,
       claim=r"typical forward speed $U_n$: 15--30 cm/s")
def table_speed_range() -> Finding:
    U_star = _computed()["U_star"]
    ok = 15 <= U_star <= 30
    quoted = _rounds_to(U_star, *PRINTED_TABLE["U_star"])
    ev = (rf"With the table's E values the solo flyer's mean speed is $U^*$ times the dimensionless mean speed "
          rf"(close to 1), about ${U_star:.0f}\ \mathrm{{cm/s}}$, "
          rf"{'inside' if ok else 'outside'} the quoted range of 15 to 30 cm/s (the text itself quotes "
          rf"$U^*\approx68\ \mathrm{{cm/s}}$).")
    if ok:
        return Finding("agrees", why="$U^*$ lies in the quoted range", evidence=ev, numbers={"U_star": U_star})
    return Finding("typo" if quoted else "substantive error",
                   why=r"the range contradicts the table's own E values, but the text's $U^*\approx68$ cm/s is "
                       "right and no dimensionless result uses the range",
                   corrected=rf"U^*={U_star:.1f}\ \mathrm{{cm/s}}\text{{ for the E values}}", evidence=ev, numbers={"U_star": U_star})
