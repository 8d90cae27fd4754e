"""Figures, tables and equations of the drag-law chapter: the model with drag :math:`D\\propto U^\\beta`.

Each function takes what the chapter computed (leaders solved with their own :math:`\\beta`, the
error fits of ``beyond.drag_law``, Floquet results, the symbolic expansions of ``symbolic.drag``)
and returns a :class:`~flapping_formations.plotting.style.Plot`, a Markdown table or display
equations (:class:`IPython.display.Math`).
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import COLORS, Plot

__all__ = ["expansion_equations", "mean_speed_table", "speed_profiles", "error_order_table", "error_orders",
           "order_summary", "quadratic_values", "linearisation_equations", "averaging_equations", "boundary_table",
           "criterion_evidence", "multiplier_table", "modulus_evidence", "pair_table", "pair_evidence",
           "map_difference_table", "largest_differences", "map_difference_values", "map_evidence", "formations",
           "formation_values", "formation_evidence"]

APPROXIMATIONS = ("first order", "first order + C", "second order", "mean speed")
_MARKERS = {1.0: "o", 1.5: "s", 2.0: "^"}


def _md(rows):
    from IPython.display import Markdown
    return Markdown("\n".join(rows))


def _beta_color(i: int, n: int):
    import matplotlib.pyplot as plt
    return plt.get_cmap("viridis")(0.9 * i / max(1, n - 1))


def _keys(mapping: dict, what: str):
    """The first and second entries of a mapping keyed by pairs, each in order of first appearance."""
    if not isinstance(mapping, dict) or not mapping:
        raise ValueError(f"{what} must be a non-empty dict keyed by pairs; got {mapping!r}")
    if not all(isinstance(k, tuple) and len(k) == 2 for k in mapping):
        raise ValueError(f"{what} must be keyed by pairs; got keys {list(mapping)!r}")
    return list(dict.fromkeys(k[0] for k in mapping)), list(dict.fromkeys(k[1] for k in mapping))


def expansion_equations(expansion: dict, fourth: dict):
    r"""The solo flyer's expansion for symbolic :math:`\beta` as display equations.

    ``expansion`` and ``fourth`` are :func:`flapping_formations.symbolic.drag.expansion` and
    ``symbolic.drag.mean_fourth_order()``: :math:`A_0, B, C, R, \varphi`, then
    :math:`C` in terms of :math:`R` and the small-:math:`\gamma` form of :math:`C_4`.
    """
    import sympy as sp
    from IPython.display import Math

    out = [Math(f"{name} = {sp.latex(expansion[key])}")
           for name, key in [("A_0", "A0"), ("B", "B"), ("C", "C"), ("R=2|A_0|", "R"), ("\\varphi", "phi")]]
    out.append(Math(r"C=" + sp.latex(sp.factor(expansion["C_in_R"])) + r"\,R^2,\qquad C_4\to "
                    + sp.latex(fourth["in_R4"]) + r"\,R^4\quad(\gamma\to0)"))
    return out


def mean_speed_table(leaders: dict, C, C4):
    r"""Mean speed of the periodic orbit against :math:`1+C` and :math:`1+C+C_4` (a Markdown table).

    ``leaders`` is keyed by ``(beta, gamma)``: the solved leaders.  ``C`` and ``C4`` are the two
    corrections, either dicts with the same keys or callables ``(gamma, beta)``
    (``beyond.drag_law.C`` and ``C4``).
    """
    _keys(leaders, "leaders")
    if callable(C):
        C = {(b, g): C(g, b) for b, g in leaders}
    if callable(C4):
        C4 = {(b, g): C4(g, b) for b, g in leaders}
    rows = ["| $\\beta$ | $\\gamma$ | $\\bar U$ (periodic orbit) | $1+C$ | $1+C+C_4$ | $\\bar U-(1+C)$ |",
            "|---|---|---|---|---|---|"]
    for (b, g), L in leaders.items():
        c = float(C[b, g])
        rows.append(f"| {b:g} | {g:g} | {L.mean_speed:.12f} | {1 + c:.12f} | {1 + c + float(C4[b, g]):.12f} | "
                    f"{number(L.mean_speed - 1 - c)} |")
    return _md(rows)


def speed_profiles(t, profiles: dict) -> Plot:
    r"""The solo flyer's speed over one period for each drag exponent (figure ``drag_speed_profiles``).

    ``profiles`` maps ``(gamma, beta)`` to ``(U, U_composite)``: the periodic orbit and the composite
    approximation sampled at ``t``.  One panel per :math:`\gamma`, one colour per :math:`\beta`.
    """
    import matplotlib.pyplot as plt

    gammas, betas = _keys(profiles, "profiles")
    t = np.asarray(t, dtype=float)
    fig, axes = plt.subplots(1, len(gammas), figsize=(11, 3.8), sharex=True)
    axes = np.atleast_1d(axes)
    data = {"t": t}
    for ax, g in zip(axes, gammas):
        for i, b in enumerate(betas):
            U, composite = profiles[g, b]
            ax.plot(t, U, color=_beta_color(i, len(betas)), lw=2.2, label=f"$\\beta={b:g}$")
            ax.plot(t, composite, "--", color="k", lw=0.9)
            data[f"U_beta{b:g}_gamma{g:g}"] = U
        ax.set_title(f"$\\gamma={g:g}$")
        ax.set_xlabel("$t$")
    axes[0].set_ylabel("$U_1(t)$")
    axes[0].legend()
    return Plot(fig, data)


def _order(fit, k):
    s = fit.slopes[k]
    return f"exact (max error {number(fit.errors[k].max(), 1)})" if s is None else f"{s:.2f}"


def error_order_table(fits: dict):
    r"""Fitted exponent :math:`p` of error :math:`\propto\gamma^p` of each approximation, per :math:`\beta`.

    ``fits`` maps :math:`\beta` to an :class:`~flapping_formations.beyond.drag_law.ErrorOrders`; the
    :math:`\gamma` range of the fits heads the table.
    """
    if not isinstance(fits, dict) or not fits:
        raise ValueError(f"fits must be a non-empty dict beta -> ErrorOrders; got {fits!r}")
    gs = next(iter(fits.values())).gamma
    rows = ["| $\\beta$ | first order | first order + $C$ | second order | mean speed $\\bar U-(1+C)$ |",
            "|---|---|---|---|---|"]
    for b, fit in fits.items():
        rows.append(f"| {b:g} | " + " | ".join(_order(fit, k) for k in APPROXIMATIONS) + " |")
    from IPython.display import Markdown
    return Markdown("Fitted exponent $p$ of error $\\propto\\gamma^p$, $\\gamma\\in[%g, %g]$:\n\n" % (gs[0], gs[-1])
                    + "\n".join(rows))


def error_orders(fits: dict) -> Plot:
    r"""Error of first order with the mean correction and of the mean speed against :math:`\gamma`
    (figure ``drag_error_orders``); ``fits`` maps :math:`\beta` to an ``ErrorOrders``."""
    import matplotlib.pyplot as plt

    if not isinstance(fits, dict) or not fits:
        raise ValueError(f"fits must be a non-empty dict beta -> ErrorOrders; got {fits!r}")
    gs = next(iter(fits.values())).gamma
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.9), sharey=True)
    data = {"gamma": gs}
    for ax, k in zip(axes, ("first order + C", "mean speed")):
        for i, (b, fit) in enumerate(fits.items()):
            v = fit.errors[k]
            ax.loglog(gs, np.maximum(v, 1e-17), "o-", ms=4, color=_beta_color(i, len(fits)), label=f"$\\beta={b:g}$")
            data[f"{k}_beta{b:g}"] = v
        ax.set_title(k)
        ax.set_xlabel(r"$\gamma$")
    axes[0].set_ylabel("largest error")
    axes[0].legend()
    return Plot(fig, data)


def order_summary(fits: dict, skip=(1.0,)) -> str:
    """The fitted orders of every :math:`\\beta` not in ``skip``, for a claim's evidence."""
    return "; ".join(f"$\\beta={b:g}$: " + ", ".join(_order(fit, k) for k in fit.slopes)
                     for b, fit in fits.items() if b not in skip)


def quadratic_values(check) -> dict:
    r"""The numbers the chapter's paragraph on quadratic drag quotes, for ``glue``.

    ``check`` is a :class:`~flapping_formations.beyond.drag_law.QuadraticCheck`: the two mean speeds and the
    excess over :math:`1+C` in units of :math:`R^4` as floats; :math:`C_4`, the difference of the routes and the
    excess as Markdown numbers (:func:`~flapping_formations.plotting.figures.number`).
    """
    from IPython.display import Markdown
    return {"orbit": float(check.mean_speed), "riccati": float(check.riccati), "in_R4": float(check.in_R4),
            "C4": Markdown(number(check.C4, 4)), "difference": Markdown(number(check.difference, 2)),
            "excess": Markdown(number(check.excess, 4))}


def linearisation_equations(lin: dict):
    r"""The pair's linearisation for general :math:`\beta` and Liouville's modulus (two display equations);
    ``lin`` is :func:`flapping_formations.symbolic.drag.linearisation`."""
    import sympy as sp
    from IPython.display import Math

    return [Math(r"\begin{gathered}\dot x=u,\\ \dot u=" + sp.latex(lin["dX"]) + r"\,x" + sp.latex(lin["dU"])
                 + r"\,u\Big|_{s=t_2(t)}\end{gathered}"),
            Math(r"\begin{gathered}\det M=\exp\Big(\int_0^1\mathrm{tr}\,A\,dt\Big)=e^{-\gamma\beta\langle U_1^{\beta-1}\rangle},\\"
                 r"|\mu_{1,2}|=" + sp.latex(lin["mu_abs"].subs(lin["m_beta"], sp.Symbol(r"\langle U_1^{\beta-1}\rangle")))
                 + r"\ \text{for a complex pair}\end{gathered}")]


def averaging_equations(av: dict, sigma):
    r"""The averaged criterion :math:`S`, :math:`q_0` and the first-order correction :math:`q_1`
    (two display equations); ``av`` is :func:`flapping_formations.symbolic.drag.averaged`, ``sigma``
    the sign symbol :math:`q_1` is collected in."""
    import sympy as sp
    from IPython.display import Math

    return [Math(r"\begin{gathered}S=" + sp.latex(av["S"]) + r",\\ q_0=" + sp.latex(av["q0"]) + r"\end{gathered}"),
            Math(r"q_1=" + sp.latex(sp.collect(sp.expand(av["first"]), sigma)))]


def boundary_table(boundaries):
    r"""Floquet stability boundaries against the leading and the first-order criterion (a Markdown table).

    ``boundaries`` is a :class:`~flapping_formations.beyond.drag_law.CriterionCheck`.
    """
    rows = ["| $\\gamma$ | sign | Floquet boundary | error of $S=0$ | error of $q_0+\\gamma q_1=0$ |", "|---|---|---|---|---|"]
    for g, sg, dn, d0, d1 in boundaries.rows:
        rows.append(f"| {g:g} | {sg:+d} | {dn:.8f} | {number(dn - d0)} | {number(dn - d1)} |")
    return _md(rows)


def criterion_evidence(check) -> str:
    r"""The largest boundary error of the leading and of the first-order criterion (a ``CriterionCheck``)."""
    return (f"largest error: {number(max(check.errors_leading), 2)} with $S=0$, "
            f"{number(max(check.errors_first), 2)} with $q_0+\\gamma q_1=0$")


def multiplier_table(results: dict, closed: float):
    r"""The pair's Floquet multipliers at each ``(d, sign)`` of ``results`` (``TwoFlyerStability``), their
    modulus and, for a complex pair, the closed-form modulus ``closed`` (a Markdown table)."""
    rows = ["| $d$ | sign | multipliers (Floquet, $\\beta=3/2$) | $\\lvert\\mu\\rvert$ | closed form |", "|---|---|---|---|---|"]
    for (dd, sg), r in results.items():
        mu = r.multipliers
        pair = abs(mu[0].imag) > 1e-12
        shown = ", ".join(f"${m.real:.6f}{m.imag:+.6f}\\,i$" if pair else f"${m.real:.6f}$" for m in mu[:2])
        rows.append(f"| {dd:g} | {sg:+d} | {shown} | {abs(mu[0]):.10f} | " + (f"{closed:.10f}" if pair else "— (a real pair)")
                    + " |")
    return _md(rows)


def modulus_evidence(check, gamma: float) -> str:
    r"""How far the complex pairs of a ``PairCheck`` are from the closed-form modulus (paper's law, leader ``gamma``)."""
    dev = check.pair_deviation
    return (f"largest deviation {number(max(dev), 2) if dev else 'none'} over {len(dev)} complex pairs "
            f"($\\gamma={gamma:g}$, $\\beta=3/2$)")


def pair_evidence(pairs: dict) -> str:
    r"""Agreement of the nonlinear runs with the Floquet verdicts and of the complex pairs with the closed form,
    over the ``PairCheck`` of each :math:`\beta` of ``pairs``."""
    agree = [a for p in pairs.values() for a in p.agree.values()]
    dev = [x for p in pairs.values() for x in p.pair_deviation]
    return (f"{sum(agree)} of {len(agree)} ($\\beta$, $d$, sign) cases agree; complex-pair modulus matches the "
            f"closed form to {number(max(dev), 2) if dev else 'n/a'}")


def pair_table(pairs: dict):
    r"""The pair for several drag laws: multipliers, closed-form modulus, Floquet verdict and nonlinear runs.

    ``pairs`` maps :math:`\beta` to a :class:`~flapping_formations.beyond.drag_law.PairCheck` made with runs.
    """
    rows = ["| $\\beta$ | $d$ | sign | multipliers | closed form $\\lvert\\mu\\rvert$ | Floquet | nonlinear, $\\epsilon>0$ / $<0$ |",
            "|---|---|---|---|---|---|---|"]
    for b, p in pairs.items():
        for (dd, sg), r in p.stability.items():
            mu = r.multipliers
            rows.append(f"| {b:g} | {dd:g} | {sg:+d} | {mu[0]:.5f}, {mu[1]:.5f} | {p.closed:.8f} | {r.verdict} | "
                        f"{' / '.join(p.nonlinear[dd, sg])} |")
    return _md(rows)


def map_difference_table(diff: dict, neither: dict, reference: float, n_points):
    r"""Where the stability maps of each :math:`\beta` differ from those of ``reference`` (a Markdown table).

    ``diff`` maps ``(gamma, beta)`` to ``(stable-sign fraction, (in-phase, out-of-phase) Goldilocks fractions)``,
    ``neither`` maps ``(gamma, beta)`` (the reference included) to the fraction with neither sign stable;
    ``n_points`` is the grid's shape ``(n_d, n_chi)``.
    """
    rows = ["| $\\gamma$ | $\\beta$ | stable sign differs from $\\beta=3/2$ | Goldilocks (in / out of phase) differs | "
            "neither sign stable |", "|---|---|---|---|---|"]
    for (g, b), fn in neither.items():
        if b == reference:
            rows.append(f"| {g:g} | {b:g} | (reference) | (reference) | {100 * fn:.1f} % |")
            continue
        ds, dg = diff[g, b]
        rows.append(f"| {g:g} | {b:g} | {100 * ds:.1f} % | {100 * dg[0]:.1f} % / {100 * dg[1]:.1f} % | {100 * fn:.1f} % |")
    return _md(rows + [f"\nPercentages of the ${n_points[0]}\\times{n_points[1]}$ grid points."])


def largest_differences(diff: dict) -> dict:
    r"""For each :math:`\gamma` of ``diff`` (as for :func:`map_difference_table`), the largest fraction of grid
    points at which a law's stable sign or a Goldilocks zone differs from the reference law's."""
    gammas, _ = _keys(diff, "diff")
    return {g: max(max(v[0], *v[1]) for (gg, b), v in diff.items() if gg == g) for g in gammas}


def map_difference_values(diff: dict, neither: dict) -> dict:
    r"""The percentages the chapter quotes from the map comparison, for ``glue``, keyed by the index ``i`` of
    each :math:`\gamma`: ``gamma_map_g{i}``, ``worst_g{i}`` (:func:`largest_differences`) and
    ``neither_{beta}_g{i}`` for every :math:`\beta` of ``neither``."""
    gammas, betas = _keys(neither, "neither")
    worst = largest_differences(diff)
    out = {}
    for i, g in enumerate(gammas):
        out[f"gamma_map_g{i}"] = float(g)
        out[f"worst_g{i}"] = float(100 * worst[g])
        out.update({f"neither_{b:g}_g{i}": float(100 * neither[g, b]) for b in betas})
    return out


def map_evidence(diff: dict, neither: dict, gamma: float) -> str:
    r"""Where linear and quadratic drag change the stable sign at leader ``gamma``, and where neither sign is stable."""
    return (f"stable sign differs from $\\beta=3/2$ at {100 * diff[gamma, 1.0][0]:.1f} % ($\\beta=1$) and "
            f"{100 * diff[gamma, 2.0][0]:.1f} % ($\\beta=2$) of the points; neither stable at "
            f"{100 * neither[gamma, 1.0]:.1f} % ($\\beta=1$), {100 * neither[gamma, 1.5]:.1f} % ($\\beta=3/2$)")


def formation_values(comparison) -> dict:
    r"""The numbers the chapter quotes from a ``FormationComparison``, for ``glue``: the largest amplitude
    difference (``spread``, Markdown) and the in-phase gaps :math:`d^*` of each :math:`\beta` (``roots_{beta}``)."""
    from IPython.display import Markdown
    return {"spread": Markdown(number(comparison.spread)),
            **{f"roots_{b:g}": ", ".join(f"{r:.5f}" for r in roots) for b, roots in comparison.roots.items()}}


def formation_evidence(comparison) -> str:
    """The evidence of the claim on formations: branches counted alike, largest amplitude and :math:`d^*` shifts."""
    return (f"same number of $d^*$ branches for every $\\beta$; amplitudes differ by at most "
            f"{number(comparison.spread, 2)}, $d^*$ by {number(comparison.shift, 2)}")


def formations(comparison, *, gamma: float, chi: float) -> Plot:
    r"""Limit amplitudes and unit-amplitude gaps for several drag laws (figure ``drag_formations``).

    ``comparison`` is a :class:`~flapping_formations.beyond.drag_law.FormationComparison`: its amplitudes
    against the gap (left) and its branches :math:`d^*(\chi)` (right; an empty branch is not drawn).  Blue in
    phase, red out of phase; line style and marker by :math:`\beta`.
    """
    import matplotlib.pyplot as plt

    betas, _ = _keys(comparison.amplitude, "comparison.amplitude")
    colors = {"in-phase": COLORS["in"], "out-of-phase": COLORS["out"]}
    styles = dict(zip(betas, ["-", "--", ":"]))
    d = np.asarray(comparison.d, dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2))
    data = {"d": d}
    below = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.17), "ncol": 2, "fontsize": 10}   # off the data
    for (b, signs), a in comparison.amplitude.items():
        axes[0].plot(d, a, styles[b], color=colors[signs], lw=1.6, label=f"{signs}, $\\beta={b:g}$")
        data[f"amp_{signs}_beta{b:g}"] = a
    axes[0].axhline(1, color="0.4", lw=0.8)
    axes[0].set_ylim(0, 2.6)
    axes[0].set_xlabel("$d$")
    axes[0].set_ylabel(r"$2|\hat V_\infty^1|$")
    axes[0].set_title(f"(a) limit amplitude, $\\gamma={gamma:g}$, $\\chi={chi:g}$", fontsize=11)
    axes[0].legend(**below)
    for (b, signs), (rr, cc) in comparison.branches.items():
        if len(rr):
            axes[1].plot(rr, cc, _MARKERS.get(b, "x"), color=colors[signs], ms=4, mfc="none", label=f"{signs}, $\\beta={b:g}$")
            data[f"dstar_{signs}_beta{b:g}_d"] = rr
            data[f"dstar_{signs}_beta{b:g}_chi"] = cc
    axes[1].set_yscale("log")
    axes[1].set_xlabel("$d^*$")
    axes[1].set_ylabel(r"$\chi$")
    axes[1].set_title("(b) gaps where the limit amplitude is 1", fontsize=11)
    axes[1].legend(**below)
    return Plot(fig, data)
