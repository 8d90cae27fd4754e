r"""Figures and tables of the separation-preserving strategies (chapters in-phase, out-of-phase, harmonics,
leader-harmonics): the flapping along a chain, its limit, its Fourier coefficients and the small-:math:`\gamma` theory.

Each function takes the result objects a chapter computed (``SeparationFlapping`` and ``LimitFlapping``
of :func:`flapping_formations.separation_flapping` and :func:`flapping_formations.limit_flapping`,
``StrategyComparison``, ``ConvergenceInN`` and ``FourierSweep`` of
:mod:`flapping_formations.analysis.separation`) and returns a :class:`~flapping_formations.plotting.style.Plot`
or a numbered table (:func:`flapping_formations.plotting.tables.table`).  Curves of the small-:math:`\gamma`
theory (from :mod:`flapping_formations.symbolic.separation`, which this layer does not import) are handed in
as arrays.
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import COLORS, Plot
from .tables import table

__all__ = ["chain_profiles", "energy_table", "amplitude_table", "strategy_amplitudes", "cheaper_table",
           "crossings_text", "even_modes_table", "convergence_panels", "convergence_table", "limit_harmonics", "harmonic_ratios",
           "first_order_sums", "two_frequency_table", "two_frequency_numbers", "mode_amplitudes", "mode_errors_text"]

_LETTERS = "abcdefghijklmnopqrstuvwxyz"


def _grid(results: dict, what: str):
    """The gammas and gaps of a mapping ``(gamma, d) -> result`` that holds every pair of them once."""
    if not isinstance(results, dict) or not results:
        raise ValueError(f"{what} must be a non-empty dict (gamma, d) -> result; got {results!r}")
    if not all(isinstance(k, tuple) and len(k) == 2 for k in results):
        raise ValueError(f"{what} must be keyed by (gamma, d) pairs; got keys {list(results)}")
    gammas = list(dict.fromkeys(k[0] for k in results))
    ds = list(dict.fromkeys(k[1] for k in results))
    if len(results) != len(gammas) * len(ds):
        raise ValueError(f"{what} must hold every (gamma, d) of gammas {gammas} and gaps {ds}; got {list(results)}")
    return gammas, ds


def _out_of_phase(lim) -> bool:
    return lim.signs == "out-of-phase"


def chain_profiles(chains: dict, t, *, n_ramp: int, dashed: str = "limit") -> Plot:
    r"""The flapping :math:`V_n(t)` of a chain, one panel per :math:`(\gamma, d)` (rows :math:`\gamma`, columns ``d``).

    Parameters
    ----------
    chains : dict of (float, float) -> (SeparationFlapping, LimitFlapping)
        The chain and its limit for every leader ``gamma`` and gap ``d`` (all pairs of them).  Out of
        phase (the limit's ``signs``) the sign-modified :math:`(-1)^{n+1}V_n` is drawn.
    t : array_like, shape (n_t,)
        Times of the curves.
    n_ramp : int
        Flyers ``2..n_ramp`` are drawn in a colour ramp (colour bar), the leader in grey.
    dashed : {'limit', 'last'}
        The dashed red curve: the exact limit, or the chain's last flyer ``N``.

    Returns
    -------
    Plot
        Data: ``t`` and per panel flyers ``1..n_ramp`` and the dashed curve (``V``, or ``P`` sign-modified).
    """
    import matplotlib.pyplot as plt

    gammas, ds = _grid(chains, "chains")
    if dashed not in ("limit", "last"):
        raise ValueError(f"dashed must be 'limit' or 'last'; got {dashed!r}")
    n_min = min(S.n_flyers for S, _ in chains.values())
    if not isinstance(n_ramp, (int, np.integer)) or not 2 <= n_ramp <= n_min:
        raise ValueError(f"n_ramp must be an integer in [2, {n_min}] (the flyers of the chains); got {n_ramp!r}")
    t = np.asarray(t, dtype=float)
    fig, axes = plt.subplots(len(gammas), len(ds), figsize=(11, 6.2), sharex=True, sharey="row", squeeze=False)
    cmap = plt.get_cmap("winter")
    norm = plt.Normalize(2, n_ramp)
    data = {"t": t}
    for r, g in enumerate(gammas):
        for c, d in enumerate(ds):
            ax, (S, lim) = axes[r, c], chains[(g, d)]
            out = _out_of_phase(lim)
            V, p = (S.V(t, sign_modified=True), "P") if out else (S.V(t), "V")
            if dashed == "last":
                last, key, label = V[S.n_flyers - 1], f"{p}{S.n_flyers}", f"$n=N={S.n_flyers}$"
            else:
                last, key, label = lim.V(t), f"{p}inf", r"limit $n\to\infty$" if out else r"$V_\infty$"
            ax.plot(t, V[0], color=COLORS["leader"], lw=2.5, label="leader $V_1$")
            for m in range(2, n_ramp + 1):
                ax.plot(t, V[m - 1], color=cmap(norm(m)), lw=1.1)
            ax.plot(t, last, "--", color=COLORS["limit"], lw=1.8, label=label)
            ax.set_title(f"({_LETTERS[r * len(ds) + c]}) $\\gamma={g:g}$, $d={d:g}$")
            if r == len(gammas) - 1:
                ax.set_xlabel("$t$")
            if c == 0:
                ax.set_ylabel("$(-1)^{n+1}V_n(t)$" if out else "$V_n(t)$")
            for m in range(1, n_ramp + 1):
                data[f"{p}{m}_g{g:g}_d{d:g}"] = V[m - 1]
            data[f"{key}_g{g:g}_d{d:g}"] = last
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside upper center", ncol=2, fontsize=10)
    cb = fig.colorbar(plt.cm.ScalarMappable(cmap=cmap, norm=norm), ax=axes, shrink=0.85, pad=0.01)
    cb.set_label("flyer $n$ (2 to %d)" % n_ramp)
    return Plot(fig, data)


def _reading(cheaper: bool) -> str:
    return "cheaper" if cheaper else "costlier"


def energy_table(chains: dict, t, *, name: str, caption: str):
    r"""Per :math:`(\gamma, d)`: amplitude and RMS of the limit against solo flight (amplitude 1).

    In phase also the last flyer's amplitude and RMS and its largest distance from the limit on ``t``;
    out of phase the sign-modified limit and the last flyer's RMS.  ``chains`` as for :func:`chain_profiles`.
    """
    gammas, ds = _grid(chains, "chains")
    t = np.asarray(t, dtype=float)
    if _out_of_phase(next(iter(chains.values()))[1]):
        rows = ["| $\\gamma$ | $d$ | $2\\lvert\\hat V_\\infty^1\\rvert$ | $\\lVert V_\\infty\\rVert_2$ | $\\lVert V_N\\rVert_2$ | "
                "reading |", "|---|---|---|---|---|---|"]
        for g in gammas:
            for d in ds:
                S, lim = chains[(g, d)]
                a = 2 * abs(lim.fourier(1)[1])
                rows.append(f"| {g:g} | {d:g} | {a:.3f} | {lim.rms():.3f} | {S.rms()[S.n_flyers - 1]:.3f} | "
                            f"{_reading(a < 1)} than solo |")
        return table(rows, name=name, caption=caption)
    rows = ["| $\\gamma$ | $d$ | $2\\lvert\\hat V_N^1\\rvert$ | $\\lVert V_N\\rVert_2$ | $2\\lvert\\hat V_\\infty^1\\rvert$ | "
            "$\\lVert V_\\infty\\rVert_2$ | vs solo | $\\max_t\\lvert V_N-V_\\infty\\rvert$ |", "|---|---|---|---|---|---|---|---|"]
    for g in gammas:
        for d in ds:
            S, lim = chains[(g, d)]
            n = S.n_flyers - 1
            ainf = 2 * abs(lim.fourier(1)[1])
            gap = np.max(np.abs(lim.V(t) - S.V(t)[n]))
            rows.append(f"| {g:g} | {d:g} | {2 * abs(S.fourier(1)[n, 1]):.3f} | {S.rms()[n]:.3f} | {ainf:.3f} | "
                        f"{lim.rms():.3f} | {_reading(ainf < 1)} | {number(gap, 2)} |")
    return table(rows, name=name, caption=caption)


def amplitude_table(chains: dict, theory: dict, n_check, *, name: str, caption: str):
    r"""Computed first-harmonic amplitudes :math:`2|\hat V_n^1|` against the small-:math:`\gamma` :math:`|J_n|`.

    ``chains`` maps ``gamma`` to (SeparationFlapping with at least ``max(n_check)`` flyers, LimitFlapping);
    ``theory`` maps ``gamma`` to ``(R, [|J_n| for n in n_check], |J_inf|)``.
    """
    n_check = [int(m) for m in n_check]
    if not n_check or set(theory) != set(chains):
        raise ValueError(f"n_check must name flyers and theory must have the gammas of chains {list(chains)}; "
                         f"got n_check={n_check!r}, theory for {list(theory)}")
    rows = ["| $\\gamma$ | $R$ | " + " | ".join(f"$n={m}$: $2\\lvert\\hat V_n^1\\rvert$ / $\\lvert J_n\\rvert$" for m in n_check)
            + " | $\\infty$ |", "|---|---|" + "---|" * (len(n_check) + 1)]
    for g, (S, lim) in chains.items():
        R, jn, jinf = theory[g]
        c = S.fourier(1)[:, 1]
        cells = [f"{2 * abs(c[m - 1]):.4f} / {j:.4f}" for m, j in zip(n_check, jn)]
        cells.append(f"{2 * abs(lim.fourier(1)[1]):.4f} / {jinf:.4f}")
        rows.append(f"| {g:g} | {R:.3f} | " + " | ".join(cells) + " |")
    return table(rows, name=name, caption=caption)


def strategy_amplitudes(comparisons: dict, theory: dict, *, ymax: float = 3.0) -> Plot:
    r"""Amplitudes :math:`2|\hat V_\infty^1(d)|` of the two strategies, one panel per :math:`\gamma`.

    ``comparisons`` maps ``gamma`` to a ``StrategyComparison`` (all on the same gaps), ``theory`` maps
    ``gamma`` to the small-:math:`\gamma` curves :math:`(|J_\infty|, |Q_\infty|)` on those gaps.  Shaded: in
    phase is the cheaper strategy; dotted: the solo amplitude 1.
    """
    import matplotlib.pyplot as plt

    if not comparisons or set(theory) != set(comparisons):
        raise ValueError(f"comparisons must be a non-empty dict gamma -> StrategyComparison and theory must have its "
                         f"gammas; got {list(comparisons)} and {list(theory)}")
    d = next(iter(comparisons.values())).d
    fig, axes = plt.subplots(1, len(comparisons), figsize=(11, 3.9), sharey=True, squeeze=False)
    axes = axes[0]
    data = {"d": d}
    for ax, (g, sc) in zip(axes, comparisons.items()):
        if not np.array_equal(sc.d, d):
            raise ValueError(f"comparisons must share their gaps; gamma={g:g} has other gaps")
        absJ, absQ = (np.asarray(a, dtype=float) for a in theory[g])
        for lo, hi in sc.cheaper("in-phase"):
            ax.axvspan(lo, hi, color=COLORS["in"], alpha=0.08, lw=0)
        ax.plot(d, sc.amplitude_in, color=COLORS["in"], label="in phase, numerics")
        ax.plot(d, sc.amplitude_out, color=COLORS["out"], label="out of phase, numerics")
        ax.plot(d, absJ, "--", color=COLORS["in"], lw=1.2, label=r"$|J_\infty|$")
        ax.plot(d, absQ, "--", color=COLORS["out"], lw=1.2, label=r"$|Q_\infty|$")
        ax.axhline(1, color="0.3", lw=0.8, ls=":")
        ax.set_title(f"$\\gamma={g:g}$")
        ax.set_xlabel("$d$")
        ax.set_ylim(0, ymax)
        data.update({f"amp_in_g{g:g}": sc.amplitude_in, f"amp_out_g{g:g}": sc.amplitude_out,
                     f"absJinf_g{g:g}": absJ, f"absQinf_g{g:g}": absQ})
    axes[0].set_ylabel(r"$2|\hat V_\infty^1|$")
    axes[-1].legend(loc="upper right", fontsize=10.5)
    return Plot(fig, data)


def _intervals(iv) -> str:
    return " ∪ ".join(f"({a:.3f}, {b:.3f})" for a, b in iv) or "none"


def cheaper_table(comparisons: dict, *, name: str, caption: str):
    r"""Per :math:`\gamma` (a ``StrategyComparison`` each): where each strategy is the cheaper one, where its amplitude is below 1,
    and the largest amplitude of the cheaper strategy."""
    rows = ["| $\\gamma$ | in phase cheaper | out of phase cheaper | in phase amplitude < 1 | out of phase amplitude < 1 | "
            "largest amplitude of the cheaper strategy |", "|---|---|---|---|---|---|"]
    for g, sc in comparisons.items():
        rows.append(f"| {g:g} | {_intervals(sc.cheaper('in-phase'))} | {_intervals(sc.cheaper('out-of-phase'))} | "
                    f"{_intervals(sc.below_one('in-phase'))} | {_intervals(sc.below_one('out-of-phase'))} | "
                    f"{np.max(np.minimum(sc.amplitude_in, sc.amplitude_out)):.3f} |")
    return table(rows, name=name, caption=caption)


def crossings_text(comparisons: dict) -> str:
    r"""The gaps where the strategies exchange, per :math:`\gamma` (a ``StrategyComparison`` each), as MyST Markdown."""
    return "; ".join(f"{', '.join(f'{x:.3f}' for x in sc.crossings)} ($\\gamma={g:g}$)" for g, sc in comparisons.items())


def even_modes_table(flappings: dict, *, k_max: int, name: str, caption: str):
    r"""Per :math:`(\gamma, d)` (-> SeparationFlapping): the half-period antisymmetry :math:`V_n(t+\frac12)+V_n(t)`
    on 256 times of half a period, the largest even coefficients (modes 2 and 4) and the largest third one."""
    _grid(flappings, "flappings")
    if not isinstance(k_max, (int, np.integer)) or k_max < 4:
        raise ValueError(f"k_max must be an integer >= 4 (modes 2, 3 and 4 are tabulated); got {k_max!r}")
    tt = np.linspace(0, 0.5, 256, endpoint=False)
    rows = ["| $\\gamma$ | $d$ | $\\max_{n,t}\\lvert V_n(t+\\frac12)+V_n(t)\\rvert$ | "
            "$\\max_n\\lvert\\hat V_n^2\\rvert,\\lvert\\hat V_n^4\\rvert$ | $\\max_n\\lvert\\hat V_n^3\\rvert$ |",
            "|---|---|---|---|---|"]
    for (g, d), S in flappings.items():
        c = np.abs(S.fourier(k_max))
        rows.append(f"| {g:g} | {d:g} | {number(np.max(np.abs(S.V(tt + 0.5) + S.V(tt))), 2)} | "
                    f"{number(np.max(c[:, [2, 4]]), 2)} | {np.max(c[:, 3]):.3f} |")
    return table(rows, name=name, caption=caption)


def convergence_panels(conv: dict) -> Plot:
    r"""Distance :math:`|\hat V_n^k-\hat V_\infty^k|` of each Fourier mode from the limit along the chain, one panel
    per :math:`(\gamma, d)` (-> ``ConvergenceInN``), with the predicted decay :math:`e^{-(n-1)\delta/\chi}`.

    Odd modes solid with circles, even modes dotted with squares; values below :math:`10^{-18}` drawn there.
    """
    import matplotlib.pyplot as plt

    gammas, ds = _grid(conv, "conv")
    kcol = plt.get_cmap("tab10")
    fig, axes = plt.subplots(len(gammas), len(ds), figsize=(11, 6.4), sharex=True, sharey=True, squeeze=False)
    data = {"n": next(iter(conv.values())).n}
    for r, g in enumerate(gammas):
        for c, d in enumerate(ds):
            ax, cv = axes[r, c], conv[(g, d)]
            for kk in range(1, cv.coefficients.shape[1]):
                dist = np.abs(cv.coefficients[:, kk] - cv.limit[kk])
                ax.semilogy(cv.n, np.maximum(dist, 1e-18), "o-" if kk % 2 else "s:", ms=3.2, color=kcol(kk - 1), lw=1.2,
                            label=f"$k={kk}$")
                data[f"absV_k{kk}_g{g:g}_d{d:g}"] = np.abs(cv.coefficients[:, kk])
                data[f"dist_k{kk}_g{g:g}_d{d:g}"] = dist
            ax.semilogy(cv.n, np.exp(-cv.predicted_rate * (cv.n - 1)), "-", color="0.55", lw=2.5, alpha=0.5, zorder=0,
                        label=r"$e^{-(n-1)\delta/\chi}$" if (r, c) == (0, 0) else None)
            ax.set_title(f"({_LETTERS[r * len(ds) + c]}) $\\gamma={g:g}$, $d={d:g}$")
            if r == len(gammas) - 1:
                ax.set_xlabel("flyer $n$")
            if c == 0:
                ax.set_ylabel(r"$|\hat V_n^k-\hat V_\infty^k|$")
            ax.set_ylim(1e-18, 3)
    axes[0, -1].legend(loc="center right", ncol=1, fontsize=10.5)
    return Plot(fig, data)


def convergence_table(conv: dict, one_plus_C: dict, chi, *, name: str, caption: str):
    r"""Fitted against predicted decay rates along the chain, per :math:`(\gamma, d)` (-> ``ConvergenceInN``);
    ``one_plus_C`` maps ``gamma`` to the small-:math:`\gamma` mean speed :math:`1+C`."""
    rows = ["| $\\gamma$ | $d$ | fitted rate | $\\delta/\\chi=d/(\\bar U\\chi)$ | $\\tilde d/\\chi=d/((1+C)\\chi)$ | "
            "relative difference |", "|---|---|---|---|---|---|"]
    for (g, d), cv in conv.items():
        dt = d / one_plus_C[g] / chi
        rows.append(f"| {g:g} | {d:g} | {cv.rate:.4f} | {cv.predicted_rate:.4f} | {dt:.4f} | "
                    f"{cv.rate / cv.predicted_rate - 1:+.2%} |")
    return table(rows, name=name, caption=caption)


def _phase_ticks(phases):
    """Phase-axis limits and ticks in multiples of pi/2 (or pi on a long range), labelled in pi."""
    lo = np.floor(min(p.min() for p in phases) / np.pi * 2) / 2
    hi = np.ceil(max(p.max() for p in phases) / np.pi * 2) / 2
    ticks = np.arange(lo, hi + 0.25, 0.5 if hi - lo <= 3 else 1.0)
    names = {0: "0", 1: r"$\pi$", -1: r"$-\pi$"}
    return lo, hi, ticks, [names[t] if t in names else f"${t:g}\\pi$" for t in ticks]


def limit_harmonics(gammas, coefficients: dict, theory: dict) -> Plot:
    r"""Magnitude and phase of the limit's Fourier coefficients against :math:`\gamma`, one panel per gap.

    Parameters
    ----------
    gammas : array_like, shape (m,)
        The leaders' :math:`\gamma` (log axis).
    coefficients : dict of float -> ndarray of complex, shape (m, k_max + 1)
        Per gap ``d``: :math:`\hat V_\infty^k` at each ``gamma`` (rows of ``FourierSweep.coefficients``).
    theory : dict of float -> (ndarray, ndarray, ndarray)
        Per gap: the small :math:`\gamma` of the theory and its :math:`|J_\infty|/2` (k = 1) and
        :math:`R|\hat V_\infty^{3,(1)}|` (k = 3) there.

    Returns
    -------
    Plot
        Magnitudes solid (left axis), phases of the odd modes dashed (right axis, unwrapped in ``gamma``).
    """
    import matplotlib.pyplot as plt

    gammas = np.asarray(gammas, dtype=float)
    if not coefficients or set(theory) != set(coefficients):
        raise ValueError(f"coefficients must be a non-empty dict d -> array and theory must have its gaps; got "
                         f"{list(coefficients)} and {list(theory)}")
    kcol = plt.get_cmap("tab10")
    ds = list(coefficients)
    fig, axes = plt.subplots(1, len(ds), figsize=(11, 4.8), sharey=True, squeeze=False)
    axes = axes[0]
    data = {"gamma": gammas}
    for ax, d in zip(axes, ds):
        c = np.asarray(coefficients[d])
        if c.shape[0] != gammas.size:
            raise ValueError(f"coefficients[{d:g}] must have one row per gamma ({gammas.size}); got shape {c.shape}")
        axp = ax.twinx()
        phases = []
        for kk in range(1, c.shape[1]):
            ax.loglog(gammas, np.maximum(np.abs(c[:, kk]), 1e-18), "-", color=kcol(kk - 1), lw=1.6, label=f"$k={kk}$")
            ph = np.unwrap(np.angle(c[:, kk]))          # continuous in gamma (no 2 pi jumps)
            if kk % 2:
                phases.append(ph)
                axp.semilogx(gammas, ph, "--", color=kcol(kk - 1), lw=1.0)
            data[f"absV_k{kk}_d{d:g}"] = np.abs(c[:, kk])
            data[f"argV_k{kk}_d{d:g}"] = ph
        gs, first, third = theory[d]
        ax.loglog(gs, first, ":", color="k", lw=1.3, label=r"$|J_\infty|/2$" if d == ds[0] else None)
        ax.loglog(gs, third, "-.", color="k", lw=1.3, label=r"$R|\hat V_\infty^{3,(1)}|$" if d == ds[0] else None)
        lo, hi, ticks, names = _phase_ticks(phases)
        axp.set_ylim(lo * np.pi, hi * np.pi)
        axp.set_yticks(ticks * np.pi, names)
        axp.grid(False)
        if d == ds[-1]:
            axp.set_ylabel(r"phase $\arg\hat V_\infty^k$ (dashed)")
        ax.set_title(f"$d={d:g}$")
        ax.set_xlabel(r"$\gamma$")
        ax.set_ylim(1e-18, 5)
    axes[0].set_ylabel(r"$|\hat V_\infty^k|$ (solid)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=7, fontsize=10.5)
    return Plot(fig, data)


def harmonic_ratios(gammas, coefficients: dict, *, gamma_low: float = 0.1) -> dict:
    r"""The sizes of the limit's harmonics against :math:`\gamma` in words, for prose (MyST-NB ``glue``).

    ``gammas`` and ``coefficients`` as for :func:`limit_harmonics` (each gap's array has at least six columns).
    Returns a dict of glue values: ``g_lo`` (the ``gamma`` nearest ``gamma_low``) and ``g_hi`` (the largest
    ``gamma``), to three digits; ``slope3``, ``slope5`` (the largest over the gaps of the slope of
    :math:`\log|\hat V_\infty^k|` against :math:`\log\gamma`, fitted for :math:`\gamma\le` ``gamma_low``, at least two
    values); ``turn1``, ``turn35`` (the largest change over ``gammas`` of the unwrapped phase of the first harmonic,
    and of the third and fifth, in units of :math:`\pi`); as text listing the gaps in order, ``ds`` (the gaps),
    ``r3_hi``, ``r5_hi`` (third and fifth harmonic over the first at ``g_hi``), ``spread`` (largest over smallest
    first harmonic); and ``r3_lo`` (third over first at ``g_lo``, MyST Markdown, for ``{glue:md}``).
    """
    from IPython.display import Markdown

    gammas = np.asarray(gammas, dtype=float)
    mags = [np.abs(np.asarray(c)) for c in coefficients.values()]
    if not mags or any(m.shape[0] != gammas.size or m.shape[1] < 6 for m in mags):
        raise ValueError(f"coefficients must hold, per gap, one row per gamma ({gammas.size}) and modes 0 to 5; got "
                         f"shapes {[m.shape for m in mags]}")
    i_lo, i_hi = int(np.argmin(np.abs(gammas - gamma_low))), gammas.size - 1
    small = gammas <= gamma_low
    if small.sum() < 2:
        small[np.argsort(gammas)[:2]] = True
    phases = [np.unwrap(np.angle(np.asarray(c)), axis=0) / np.pi for c in coefficients.values()]

    def slope(k):
        return float(max(np.polyfit(np.log(gammas[small]), np.log(m[small, k]), 1)[0] for m in mags))

    def turn(ks):
        return float(max(np.ptp(p[:, k]) for p in phases for k in ks))

    def listed(xs):
        return ", ".join(f"{x:.2f}" for x in xs)
    return {"g_lo": float(f"{gammas[i_lo]:.3g}"), "g_hi": float(f"{gammas[i_hi]:.3g}"), "slope3": slope(3),
            "slope5": slope(5), "turn1": turn([1]), "turn35": turn([3, 5]), "ds": ", ".join(f"{d:g}" for d in coefficients),
            "r3_hi": listed(m[i_hi, 3] / m[i_hi, 1] for m in mags), "r5_hi": listed(m[i_hi, 5] / m[i_hi, 1] for m in mags),
            "spread": listed(m[:, 1].max() / m[:, 1].min() for m in mags),
            "r3_lo": Markdown(", ".join(number(m[i_lo, 3] / m[i_lo, 1], 2) for m in mags))}


def first_order_sums(first_order: dict, *, t, phi, latex):
    r"""The first-order sums :math:`V_n^{(1)}` of ``symbolic.separation.first_order()`` as display equations.

    Each summand is shown with its common factors pulled out (``sympy.factor_terms``) and its sums named
    :math:`\Delta_j` (the one holding :math:`\sin(4\pi t+\varphi)`, the difference of the two speed phases)
    and :math:`P_j`, so that each line fits the column; the named form is checked to equal the summand.
    ``t``, ``phi`` are the symbols of time and speed phase, ``latex`` prints an expression.  Returns a list of
    :class:`IPython.display.Math`, one for :math:`\chi\to\infty` and one for finite :math:`\chi`.
    """
    import sympy as sp
    from IPython.display import Math

    Dj, Pj = sp.Symbol(r"\Delta_j"), sp.Symbol(r"P_j")
    shown = []
    for case, key in ((r"\chi\to\infty", "chi_inf"), (r"\chi<\infty", "finite")):
        summand = sp.factor_terms(first_order["summand"][key])
        sums = [a for a in sp.Mul.make_args(summand) if isinstance(a, sp.Add)]
        delta = next(a for a in sums if a.has(sp.sin(4 * sp.pi * t + phi)))
        named = {Dj: delta} | ({Pj: next(a for a in sums if a is not delta)} if len(sums) > 1 else {})
        short = summand.subs({v: k for k, v in named.items()})
        if sp.simplify(short.subs(named) - first_order["summand"][key]) != 0:
            raise ValueError(f"the named form of the {key} summand differs from it: {short}")
        shown.append(Math(r"\begin{gathered}" + case + r":\quad V_n^{(1)}=\sum_{j=0}^{n-1}\sigma_{n-j}\Big[" + latex(short)
                          + r"\Big],\\ " + r",\\ ".join(f"{sp.latex(k)}={latex(v)}" for k, v in named.items())
                          + r"\end{gathered}"))
    return shown


def two_frequency_table(chains: dict, t, leader_rms: float, *, name: str, caption: str):
    r"""Per :math:`(\gamma, d)`: the limit's RMS relative to the leader's ``leader_rms``, its Fourier magnitudes
    of modes 0 to 3 and its largest velocity on ``t`` (``chains`` as for :func:`chain_profiles`)."""
    _grid(chains, "chains")
    t = np.asarray(t, dtype=float)
    rows = ["| $\\gamma$ | $d$ | $\\lVert V_\\infty\\rVert_2/\\lVert V_1\\rVert_2$ | $\\lvert\\hat V_\\infty^0\\rvert$ (mean) | "
            "$\\lvert\\hat V_\\infty^1\\rvert$ | $\\lvert\\hat V_\\infty^2\\rvert$ | $\\lvert\\hat V_\\infty^3\\rvert$ | "
            "$\\max_t\\lvert V_\\infty\\rvert$ | reading |", "|---|---|---|---|---|---|---|---|---|"]
    for (g, d), (S, lim) in chains.items():
        r, c = lim.rms(), np.abs(lim.fourier(4))
        rows.append(f"| {g:g} | {d:g} | {r / leader_rms:.3f} | {c[0]:.3f} | {c[1]:.3f} | {c[2]:.3f} | {c[3]:.3f} | "
                    f"{np.max(np.abs(lim.V(t))):.3f} | {_reading(r < leader_rms)} than solo |")
    return table(rows, name=name, caption=caption)


def two_frequency_numbers(chains: dict, leader_rms: float) -> dict:
    r"""Glue values of the limits behind a leader of RMS ``leader_rms`` (``chains`` as for :func:`chain_profiles`).

    Per :math:`(\gamma, d)`, keyed ``g<gamma>_d<d>``: ``rms_...`` (the limit's RMS over the leader's) and ``a3_...``
    (:math:`|\hat V_\infty^3|`); ``mean``: the largest :math:`|\hat V_\infty^0|`; all floats.
    """
    _grid(chains, "chains")
    out, means = {}, []
    for (g, d), (S, lim) in chains.items():
        c = np.abs(lim.fourier(4))
        out[f"rms_g{g:g}_d{d:g}"] = float(lim.rms() / leader_rms)
        out[f"a3_g{g:g}_d{d:g}"] = float(c[3])
        means.append(c[0])
    return out | {"mean": float(max(means))}


def mode_amplitudes(sweeps: dict, theory: dict, *, ymax: float = 1.6) -> Plot:
    r"""Magnitudes of the limit's Fourier coefficients against the gap, one panel per :math:`\gamma`, with the
    transfer-factor theory.

    ``sweeps`` maps ``gamma`` to a ``FourierSweep`` (all on the same gaps), ``theory`` maps ``gamma`` to
    ``{k: |c_k G_inf(k)|}`` on those gaps, for the modes ``k`` drawn (solid: numerics, dashed: theory).
    """
    import matplotlib.pyplot as plt

    if not sweeps or set(theory) != set(sweeps):
        raise ValueError(f"sweeps must be a non-empty dict gamma -> FourierSweep and theory must have its gammas; "
                         f"got {list(sweeps)} and {list(theory)}")
    colours = [COLORS["in"], "#2a9d5c", COLORS["out"], COLORS["third"]]
    d = next(iter(sweeps.values())).d
    fig, axes = plt.subplots(1, len(sweeps), figsize=(11, 3.9), sharey=True, squeeze=False)
    axes = axes[0]
    data = {"d": d}
    for ax, (g, sw) in zip(axes, sweeps.items()):
        if not np.array_equal(sw.d, d):
            raise ValueError(f"sweeps must share their gaps; gamma={g:g} has other gaps")
        c = np.abs(sw.coefficients)
        for kk, col in zip(theory[g], colours):
            th = np.asarray(theory[g][kk], dtype=float)
            ax.plot(d, c[:, kk], color=col, label=f"$|\\hat V_\\infty^{kk}|$, numerics")
            ax.plot(d, th, "--", color=col, lw=1.2, label=f"$|c_{kk}G_\\infty({kk})|$")
            data[f"absV{kk}_g{g:g}"] = c[:, kk]
            data[f"theory{kk}_g{g:g}"] = th
        ax.set_title(f"$\\gamma={g:g}$")
        ax.set_xlabel("$d$")
        ax.set_ylim(0, ymax)
    axes[0].set_ylabel("Fourier amplitude")
    axes[-1].legend(loc="upper right", fontsize=10.5)
    return Plot(fig, data)


def mode_errors_text(sweeps: dict, theory: dict):
    r"""Largest difference between numerics and theory, per :math:`\gamma` and mode (as for :func:`mode_amplitudes`), as MyST
    Markdown (an :class:`IPython.display.Markdown`, for ``{glue:md}``)."""
    from IPython.display import Markdown

    return Markdown("; ".join(f"$\\gamma={g:g}$, $k={k}$: "
                              f"{number(np.max(np.abs(np.abs(sweeps[g].coefficients[:, k]) - np.asarray(th))), 3)}"
                              for g in theory for k, th in theory[g].items()))
