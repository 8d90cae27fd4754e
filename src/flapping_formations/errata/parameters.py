"""Checks of the non-dimensionalisation and of the appendix parameter table."""

from __future__ import annotations

import math

import sympy as sp

from . import Check
from ..parameters import DimensionalParameters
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


def _rounds_to(value: float, printed: float, sig: int) -> bool:
    if value == 0:
        return printed == 0
    digits = sig - int(math.floor(math.log10(abs(value)))) - 1
    return round(value, digits) == round(printed, digits)


def checks() -> list[Check]:
    out = []
    dim = sym.dimensional()
    s = dim["symbols"]
    # gamma as printed in eq. (dimensionlessGroups)
    printed_gamma = (s["s"] * (s["C_T"] * s["mu"] / s["f"]) ** sp.Rational(1, 3)
                     * (sp.pi * s["C_D"] * s["A"] * s["rho"] * s["c"]) ** sp.Rational(2, 3)
                     / (2 ** sp.Rational(4, 3) * s["M"]))
    ratio = sp.simplify(dim["gamma"] / printed_gamma)
    out.append(Check(
        key="gamma-definition", where="eq. (dimensionlessGroups)",
        claim=r"$\gamma = s(C_T\mu/f)^{1/3}(\pi C_D A\rho c)^{2/3}/(2^{4/3}M)$",
        verdict="agrees" if ratio == 1 else "differs",
        corrected="" if ratio == 1 else sp.latex(dim["gamma"]),
        evidence=f"Matching the dimensional momentum balance to the form gamma(2V^2 - U^(3/2)) gives the "
                 f"printed gamma; SymPy ratio derived/printed = {sp.sstr(ratio)}.",
        chapter="model"))
    # gamma from Re_f, Wo, M*
    groups = ((s["C_D"] ** 2 * s["C_T"]) ** sp.Rational(1, 3) * dim["Re_f"] ** sp.Rational(2, 3)
              / (dim["Wo"] ** 2 * dim["M_star"]) * (sp.pi**5 / 2) ** sp.Rational(1, 3))
    ratio2 = sp.simplify(dim["gamma"] / groups)
    out.append(Check(
        key="gamma-groups", where="sec. Non-dimensionalisation; appendix table",
        claim=r"$\gamma=(C_D^2C_T)^{1/3}\mathrm{Re}_f^{2/3}(\pi^5/2)^{1/3}/(\mathrm{Wo}^2M^*)$ with "
              r"$\mathrm{Re}_f=\rho Afc/\mu$",
        verdict="agrees" if ratio2 == 1 else "differs",
        evidence=f"SymPy ratio of the definition to the grouped form = {sp.sstr(ratio2)}.",
        chapter="model"))
    # the table's numbers
    p = DimensionalParameters()
    computed = dict(chi=p.chi, M_star=p.M_star, Re_f=p.Re_f, Wo=p.Wo, gamma=p.gamma, U_star=p.U_star)
    for name, (printed, sig) in PRINTED_TABLE.items():
        value = computed[name]
        ok = _rounds_to(value, printed, sig)
        extra = ""
        if name == "Re_f" and not ok:
            alt = math.pi * value
            extra = (f" The printed value matches pi*rho*A*f*c/mu = {alt:.1f} (the flapping speed pi A f as "
                     f"velocity scale), not the printed definition rho*A*f*c/mu = {value:.1f}; gamma computed "
                     f"from Re_f = {alt:.0f} with the printed formula would be "
                     f"{p.gamma_from_groups * math.pi ** (2 / 3):.3f} instead of {p.gamma:.3f}.")
        out.append(Check(
            key=f"table-{name}", where="appendix table (tab:ParameterValues)",
            claim=f"{name} = {printed:g}", verdict="agrees" if ok else "differs",
            corrected="" if ok else f"{value:.4g}",
            evidence=f"Computed from the dimensional values: {value:.6g} (printed {printed:g} to {sig} "
                     f"significant figures).{extra}",
            chapter="model", numbers={"computed": value, "printed": printed}))
    # the table's typical forward speed range versus U*
    out.append(Check(
        key="table-speed-range", where="appendix table, row U_n(t)",
        claim=r"typical forward speed $U_n$: 15--30 cm/s",
        verdict="agrees" if 15 <= p.U_star <= 30 else "differs",
        corrected=f"U* = {p.U_star:.1f} cm/s for the E values",
        evidence=f"With the table's E values the solo flyer's mean speed is U* times the dimensionless mean "
                 f"speed (close to 1), i.e. about {p.U_star:.0f} cm/s, outside the quoted 15-30 cm/s range "
                 f"(the text itself quotes U* ~ 68 cm/s).",
        chapter="model", numbers={"U_star": p.U_star}))
    return out
