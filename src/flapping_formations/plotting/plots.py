"""Figures of result objects: each function takes what the package computed and returns a :class:`Plot`.

A chapter calls one of these, then :func:`flapping_formations.plotting.figures.publish` with the
plot (its figure and the plotted data, saved as CSV beside the PNG).  Layouts are chosen
for the book's column (about 750 CSS px): figures at most 10 inches wide, so that the
smallest text (9.5 pt tick labels of :func:`~flapping_formations.plotting.style.apply_style`)
shows at 9 CSS px or more.
"""

from __future__ import annotations


import numpy as np
from .figures import number
from .style import PAGE_WIDTH_IN, Plot

__all__ = [ 'perturbed_gaps', 'fleet_flapping', 'fleet_cohesion', 'stability_maps', 'delay_regions', 'noise_curves', 'tradeoff_fronts', 'tradeoff_along_gap', 'margin_price', 'gap_margin_fronts',
           'passive_peaks', 'flonon', 'wave_gains', 'separation_growth', 'separation_peaks',
           'heterogeneous_growth', 'branch_lattice_table', 'chain_outcomes', 'departure_text', 'branch_table',
           'collision_check', 'separation_regions', 'separation_run_summary', 'heterogeneous_summary',
           'heterogeneous_verdict']


def perturbed_gaps(runs: dict, *, ncols: int = 3) -> Plot:
    """Gap of every perturbed two-flyer run (figure ``numerical_stability``): one panel per ``(gamma, d)``.

    Parameters
    ----------
    runs : dict of float -> flapping_formations.analysis.perturbed.PerturbedRuns
        Runs of :func:`flapping_formations.perturbed_follower` by the leader's ``gamma``, each with
        the same separations ``d`` (both signs, both signs of ``epsilon`` per ``d``).
    ncols : int
        Panels per row; the separations of one ``gamma`` fill ``ceil(n_d / ncols)`` rows, one
        block of rows per ``gamma``.

    Returns
    -------
    Plot
        Blue: in phase, red: out of phase; solid ``epsilon > 0``, dashed ``epsilon < 0``; grey: ``d``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from .style import COLORS

    if not runs:
        raise ValueError("runs must hold at least one gamma -> PerturbedRuns entry; got an empty dict")
    if not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise ValueError(f"ncols must be a positive integer; got {ncols!r}")
    gammas = list(runs)
    d_values = list(dict.fromkeys(float(x) for x in np.asarray(runs[gammas[0]].d)))
    for g in gammas[1:]:
        if list(dict.fromkeys(float(x) for x in np.asarray(runs[g].d))) != d_values:
            raise ValueError(f"runs must share their separations d; gamma={g:g} has "
                             f"{sorted(set(np.asarray(runs[g].d)))}, gamma={gammas[0]:g} has {d_values}")
    ncols = min(ncols, len(d_values))
    rows_per = -(-len(d_values) // ncols)
    nrows = rows_per * len(gammas)
    fig, axes = plt.subplots(nrows, ncols, figsize=(PAGE_WIDTH_IN * 0.95, 1.9 * nrows + 0.9), sharex=True,
                             squeeze=False)
    data = {"t": runs[gammas[0]].t}
    blue, red = COLORS["in"], COLORS["out"]
    for b, g in enumerate(gammas):
        run = runs[g]
        for k, dd in enumerate(d_values):
            ax = axes[b * rows_per + k // ncols, k % ncols]
            for i in np.flatnonzero(np.isclose(run.d, dd)):
                ax.plot(run.t, run.gap[i], "-" if run.epsilon[i] > 0 else "--",
                        color=blue if run.sigma[i] == 1 else red, lw=1.3)
                data[f"gap_gamma{g:g}_d{dd:g}_s{int(run.sigma[i]):+d}_e{np.sign(run.epsilon[i]):+.0f}"] = run.gap[i]
            ax.axhline(dd, color="0.6", lw=0.6, zorder=0)
            ax.set_ylim(-0.03, dd + 1.05)
            ax.set_title(f"$\\gamma={g:g}$, $d={dd:g}$", fontsize=10.5)
            if k % ncols == 0:
                ax.set_ylabel("$X_1-X_2$")
        for k in range(len(d_values), rows_per * ncols):   # unused panels of the block
            axes[b * rows_per + k // ncols, k % ncols].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("$t$")
    handles = [Line2D([], [], color=blue, label=r"$\sigma_2=+1$, $\epsilon>0$"),
               Line2D([], [], color=blue, ls="--", label=r"$\sigma_2=+1$, $\epsilon<0$"),
               Line2D([], [], color=red, label=r"$\sigma_2=-1$, $\epsilon>0$"),
               Line2D([], [], color=red, ls="--", label=r"$\sigma_2=-1$, $\epsilon<0$")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


def fleet_flapping(unequal, equal, gap_error=None) -> Plot:
    r"""Separation-preserving flapping of an unequal chain beside the equal chain (figure ``fleet_flapping``).

    Parameters
    ----------
    unequal, equal : flapping_formations.analysis.fleet_flapping.FleetFlapping, flapping_formations.SeparationFlapping
        The same gap, wake and signs; ``unequal`` with its own :math:`\gamma_n`.
    gap_error : (t, error), optional
        Times and :math:`\max_n|d_n(t)-d|` of a closed-loop run with ``unequal``: a third panel.

    Returns
    -------
    Plot
        (a) the relative flapping :math:`B_n(t)` of every flyer, (b) :math:`V_n(t)` (solid: unequal,
        dashed: equal), (c) the closed-loop gap error.
    """
    import matplotlib.pyplot as plt

    if unequal.n_flyers != equal.n_flyers:
        raise ValueError(f"unequal and equal must have the same n_flyers; got {unequal.n_flyers} and {equal.n_flyers}")
    t = np.linspace(0, 1, 600)
    n_pan = 2 if gap_error is None else 3
    fig, axes = plt.subplots(1, n_pan, figsize=(PAGE_WIDTH_IN * 0.98, 3.7))
    cmap = plt.get_cmap("viridis")
    N = unequal.n_flyers
    B = unequal.relative(t)
    Vu, Ve = unequal.V(t), equal.V(t)
    data = {"t": t}
    for n in range(N):
        col = cmap(0.85 * n / max(1, N - 1))
        lab = f"$n={n + 1}$, $\\gamma_n={unequal.gammas[n]:g}$"
        axes[0].plot(t, B[n], color=col, lw=1.8, label=lab)
        axes[1].plot(t, Vu[n], color=col, lw=1.8)
        axes[1].plot(t, Ve[n], "--", color=col, lw=1.1)
        data[f"B_{n + 1}"], data[f"V_{n + 1}_unequal"], data[f"V_{n + 1}_equal"] = B[n], Vu[n], Ve[n]
    axes[0].axhline(0, color="0.6", lw=0.6)
    axes[0].set_title("(a) relative flapping $B_n$", fontsize=11)
    axes[0].legend(fontsize=9.5, loc="lower left")
    axes[1].set_title("(b) $V_n$: unequal (solid), equal (dashed)", fontsize=11)
    for ax in axes[:2]:
        ax.set_xlabel("$t$")
    if gap_error is not None:
        te, err = (np.asarray(a, dtype=float) for a in gap_error)
        axes[2].semilogy(te, np.maximum(err, 1e-17), color="k", lw=1.0)
        axes[2].set_xlabel("$t$")
        axes[2].set_title(r"(c) closed loop: $\max_n|d_n-d|$", fontsize=11)
        data["t_run"], data["gap_error"] = te, err
    return Plot(fig, data)


def fleet_cohesion(ensemble, *, rho=None) -> Plot:
    r"""Cohesive fraction against the spread, and peak gap deviation down the chain (figure ``fleet_cohesion``).

    Parameters
    ----------
    ensemble : flapping_formations.beyond.fleets.FleetEnsemble
    rho : float, optional
        Growth factor per flyer of the equal chain's lattice (:func:`flapping_formations.wave_transfer`),
        drawn as a reference slope in (b).

    Returns
    -------
    Plot
        (a) fraction of cohesive chains with 95 % Wilson intervals; (b) median (line) and
        interquartile range (band) of :math:`\max_t|d_n-d_n^{\rm lat}|` over the cohesive members, per flyer.
    """
    import matplotlib.pyplot as plt

    from matplotlib.ticker import MaxNLocator

    E = ensemble
    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.98, 4.0))
    s = E.sigma
    axes[0].errorbar(s, E.fraction, yerr=[np.maximum(E.fraction - E.low, 0), np.maximum(E.high - E.fraction, 0)], fmt="o-", color="k",
                     capsize=4, lw=1.4, ms=5)
    axes[0].set_ylim(-0.03, 1.05)
    axes[0].set_xlabel(r"spread $\sigma$ of $\ln\gamma_n$" if E.parameters.get("vary") == "gamma"
                       else r"spread $\sigma$ of $\ln a_n$")
    axes[0].set_ylabel("cohesive fraction")
    axes[0].set_title(f"(a) {E.n_members} chains per $\\sigma$, {E.parameters['t_end']:g} periods", fontsize=11)
    data = {"sigma": s, "fraction": E.fraction, "wilson_low": E.low, "wilson_high": E.high}
    cmap = plt.get_cmap("plasma")
    n = np.arange(2, E.peak.shape[2] + 2)
    data["n"] = n
    shown = [i for i in range(s.size) if s[i] > 0 and E.cohesive[i].sum() >= 3]
    for k, i in enumerate(shown):
        P = E.peak[i][E.cohesive[i]]
        q1, med, q3 = np.percentile(P, [25, 50, 75], axis=0)
        col = cmap(0.8 * k / max(1, len(shown) - 1))
        axes[1].semilogy(n, med, "o-", color=col, lw=1.6, ms=4, label=f"$\\sigma={s[i]:g}$")
        axes[1].fill_between(n, q1, q3, color=col, alpha=0.2, lw=0)
        data[f"median_sigma{s[i]:g}"], data[f"q1_sigma{s[i]:g}"], data[f"q3_sigma{s[i]:g}"] = med, q1, q3
    if rho is not None and shown:
        i = shown[0]
        m0 = np.median(E.peak[i][E.cohesive[i]][:, 0])
        axes[1].semilogy(n, m0 * rho ** (n - 2), ":", color="0.3", lw=1.4, label=f"$\\rho_{{\\max}}^{{n-2}}$ ({rho:.3f})")
    axes[1].set_xlabel("flyer $n$")
    axes[1].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1].set_ylabel(r"$\max_t|d_n-d_n^{\rm lat}|$")
    axes[1].set_title("(b) peak gap deviation, cohesive chains", fontsize=11)
    axes[1].legend(fontsize=9.5)
    return Plot(fig, data)


def stability_maps(maps: dict) -> Plot:
    r"""Which sign of the pair is stable, and the Goldilocks zones, on :math:`(d,\chi)` maps (figure ``drag_stability_maps``).

    Parameters
    ----------
    maps : dict
        Keys :math:`(\gamma,\beta)`, values the pair (FloquetMap, GoldilocksMap) from
        :func:`flapping_formations.floquet_map` and :func:`flapping_formations.goldilocks_map` on the
        same grid; one row of panels per :math:`\gamma`, one column per :math:`\beta`.

    Returns
    -------
    Plot
        Colours: only in phase stable (blue), only out of phase (red), both (purple), neither (white);
        lines: boundaries of the Goldilocks zones (blue in phase, red out of phase).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from .style import COLORS

    if not maps:
        raise ValueError("maps must hold at least one (gamma, beta) -> (FloquetMap, GoldilocksMap) entry")
    gammas = sorted({g for g, b in maps})
    betas = sorted({b for g, b in maps})
    fig, axes = plt.subplots(len(gammas), len(betas), figsize=(PAGE_WIDTH_IN * 0.98, 2.9 * len(gammas) + 1.0),
                             sharex=True, sharey=True, squeeze=False, layout="constrained")
    cmap = ListedColormap(["white", "#9dbbe8", "#eba3a0", "#a98bc9"])
    data = {}
    for i, g in enumerate(gammas):
        for j, b in enumerate(betas):
            ax = axes[i, j]
            if (g, b) not in maps:
                ax.set_visible(False)
                continue
            fm, gm = maps[g, b]
            stable_in, stable_out = fm.of(1) < 1, fm.of(-1) < 1
            cat = stable_in.astype(int) + 2 * stable_out.astype(int)
            ax.pcolormesh(fm.d, fm.chi, cat.T, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest", rasterized=True)
            for signs, col in (("in-phase", COLORS["in"]), ("out-of-phase", COLORS["out"])):
                m = gm[signs].astype(float)
                if 0 < m.mean() < 1:
                    ax.contour(fm.d, fm.chi, m.T, levels=[0.5], colors=[col], linewidths=1.6)
                data[f"goldilocks_{signs}_gamma{g:g}_beta{b:g}"] = gm[signs].astype(int).ravel()
            ax.set_yscale("log")
            ax.set_title(f"$\\gamma={g:g}$, $\\beta={b:g}$", fontsize=11)
            if i == len(gammas) - 1:
                ax.set_xlabel("$d$")
            if j == 0:
                ax.set_ylabel(r"$\chi$")
            data[f"stable_gamma{g:g}_beta{b:g}"] = cat.ravel()
    first = maps[gammas[0], betas[0]][0]
    dd, cc = np.meshgrid(first.d, first.chi, indexing="ij")
    data["d"], data["chi"] = dd.ravel(), cc.ravel()
    handles = [Patch(facecolor=cmap(1), label="in phase stable"), Patch(facecolor=cmap(2), label="out of phase stable"),
               Patch(facecolor=cmap(3), label="both stable"), Patch(facecolor="white", edgecolor="0.5", label="neither")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


def delay_regions(dmap, delay_indices, tolerable=None) -> Plot:
    """Stable signs on the :math:`(d,\\chi)` grid of a :class:`~flapping_formations.beyond.robustness.DelayMap` at a few delays, and the largest delay.

    Parameters
    ----------
    dmap : DelayMap
    delay_indices : sequence of int
        Indices into ``dmap.thrust_delay`` of the aerodynamic delays drawn (one panel each, 1 to 3 of them).
    tolerable : TolerableDelay, optional
        Root-found largest lags (:func:`~flapping_formations.beyond.robustness.tolerable_delay`) for
        the last panel; default the grid estimate ``dmap.max_delay``.

    Returns
    -------
    Plot
        Panels: blue where only :math:`\\sigma=+1` is stable, red only :math:`-1`, purple both, white
        neither; last panel ``max_delay`` (hatched where censored: stable up to the largest delay scanned).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from .style import COLORS

    idx = [int(i) for i in delay_indices]
    if not 1 <= len(idx) <= 3 or any(not 0 <= i < dmap.thrust_delay.size for i in idx):
        raise ValueError(f"delay_indices must hold 1 to 3 indices in [0, {dmap.thrust_delay.size - 1}]; got {delay_indices!r}")
    n = len(idx) + 1
    fig, axes = plt.subplots(1, n, figsize=(PAGE_WIDTH_IN * 0.98, 3.4), sharey=True, layout="constrained")
    cmap = ListedColormap(["white", COLORS["in"], COLORS["out"], "#8e5bb5"])
    D, C = np.meshgrid(dmap.d, dmap.chi, indexing="ij")
    data = {"d": D.ravel(), "chi": C.ravel()}
    for ax, i in zip(axes, idx):
        plus, minus = dmap.stable(1, i), dmap.stable(-1, i)
        code = np.where(plus & minus, 3, np.where(plus, 1, np.where(minus, 2, 0)))
        ax.pcolormesh(dmap.d, dmap.chi, code.T, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest")
        ax.set_title(f"$\\tau={dmap.thrust_delay[i]:g}$", fontsize=11)
        ax.set_xlabel("$d$")
        data[f"stable_plus_delay{dmap.thrust_delay[i]:g}"] = plus.ravel()
        data[f"stable_minus_delay{dmap.thrust_delay[i]:g}"] = minus.ravel()
    ax = axes[-1]
    top = dmap if tolerable is None else tolerable
    pm = ax.pcolormesh(dmap.d, dmap.chi, top.max_delay.T, cmap="viridis", shading="nearest", vmin=0,
                       vmax=float(dmap.thrust_delay[-1]))
    if np.any(top.censored):
        ax.contourf(dmap.d, dmap.chi, top.censored.T.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["///"])
    ax.set_title(r"largest lag $\tau_{\max}$", fontsize=11)
    ax.set_xlabel("$d$")
    fig.colorbar(pm, ax=ax, shrink=0.9)
    data["max_delay"] = top.max_delay.ravel()
    data["best_sign"] = top.best_sign.ravel()
    if tolerable is not None:
        data["max_delay_grid"] = dmap.max_delay.ravel()
    for a in axes:
        a.set_yscale("log")
    axes[0].set_ylabel(r"$\chi$")
    from matplotlib.patches import Patch
    fig.legend(handles=[Patch(color=COLORS["in"], label=r"$\sigma_2=+1$ stable"),
                        Patch(color=COLORS["out"], label=r"$\sigma_2=-1$ stable"),
                        Patch(color="#8e5bb5", label="both"), Patch(facecolor="white", edgecolor="0.5", label="neither")],
               loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


def noise_curves(outcomes) -> Plot:
    """Probability of losing the formation within the horizon against the noise level, with 95 % Wilson intervals.

    Parameters
    ----------
    outcomes : sequence of :class:`~flapping_formations.beyond.robustness.NoiseOutcomes`

    Returns
    -------
    Plot
        Left: collision or break-up; right: the two separately (collision filled, break-up open).
    """
    import matplotlib.pyplot as plt

    from .style import COLORS

    outcomes = list(outcomes)
    if not outcomes:
        raise ValueError("outcomes must hold at least one NoiseOutcomes; got none")
    colors = {"in-phase": COLORS["in"], "out-of-phase": COLORS["out"], "passive": "0.25"}
    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.95, 3.6), sharey=True, layout="constrained")
    data = {}
    seen = {}
    for o in outcomes:
        # a second configuration of the same kind (another gap or N): a lighter shade and another marker
        j = seen[o.kind] = seen.get(o.kind, -1) + 1
        c = colors.get(o.kind, "0.5")
        if j:
            from matplotlib.colors import to_rgb
            c = tuple(0.45 * np.array(to_rgb(c)) + 0.55 * np.ones(3) * (1 - 0.35 * (j - 1)))
        lab = f"{o.kind}, $N={o.n_flyers}$, $d={o.d:.3g}$"
        err = np.abs(o.ci_loss - o.p_loss[:, None]).T
        axes[0].errorbar(o.eta, o.p_loss, yerr=err, color=c, marker="o^sv"[j % 4], ms=4.5, capsize=3, lw=1.4,
                         ls="-" if j == 0 else "--", label=lab)
        for p, ci, mk, fill in ((o.p_collision, o.ci_collision, "o", c), (o.p_breakup, o.ci_breakup, "s", "white")):
            axes[1].errorbar(o.eta, p, yerr=np.abs(ci - p[:, None]).T, color=c, marker=mk, mfc=fill, ms=5,
                             capsize=3, lw=1.0, ls="-" if mk == "o" else ":")
        key = f"{o.kind}_N{o.n_flyers}" + (f"_d{o.d:.4g}" if j else "")
        data.update({f"{key}_eta": o.eta, f"{key}_p_loss": o.p_loss, f"{key}_ci_lo": o.ci_loss[:, 0],
                     f"{key}_ci_hi": o.ci_loss[:, 1], f"{key}_p_collision": o.p_collision,
                     f"{key}_p_breakup": o.p_breakup})
    axes[0].set_ylabel("probability within the horizon")
    axes[0].set_title("collision or break-up", fontsize=11)
    axes[1].set_title("collision (filled, solid) / break-up (open, dotted)", fontsize=11)
    for a in axes:
        a.set_xlabel(r"noise level $\eta$")
        a.set_ylim(-0.03, 1.03)
    axes[0].legend(fontsize=9.5, loc="lower right")   # the losses rise to the upper left of the panel
    return Plot(fig, data)


_KIND_COLORS = {"in-phase": "in", "out-of-phase": "out"}


def _kind_color(kind):
    from .style import COLORS
    return COLORS[_KIND_COLORS[kind]] if kind in _KIND_COLORS else "#2ca02c"


def tradeoff_fronts(results: dict, *, cap: float | None = None) -> Plot:
    """Cost against margin of every stable candidate, one panel per chain length, the Pareto front in black.

    Parameters
    ----------
    results : ChainTradeoffs or mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff
        By chain length N (panels in this order).
    cap : float, optional
        The largest possible margin (:func:`flapping_formations.beyond.tradeoff.margin_cap`), drawn dashed.

    Returns
    -------
    Plot
        Points coloured by their gap d (one colour scale for all panels); cost on a log scale.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    ns = list(results)
    fig, axes = plt.subplots(1, len(ns), figsize=(PAGE_WIDTH_IN * 0.95, 3.9), squeeze=False)
    axes = axes[0]
    lo = min(float(np.min(r.d_values)) for r in results.values())
    hi = max(float(np.max(r.d_values)) for r in results.values())
    data = {}
    sc = None
    for ax, n in zip(axes, ns):
        r = results[n]
        sc = ax.scatter(r.cost, r.margin, c=r.d, cmap="viridis", vmin=lo, vmax=hi, s=9, lw=0, zorder=2)
        f = r.front
        ax.plot(r.cost[f], r.margin[f], "-o", color="k", ms=3.5, lw=1.3, zorder=3, label="Pareto front")
        if cap is not None:
            ax.axhline(cap, color="0.35", lw=0.9, ls="--", zorder=1, label="ceiling $m_{\\max}$")
        ax.set_title(f"$N={n}$")
        ax.set_xscale("log")
        ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20) if r.cost.size and r.cost.min() / 1.3 <= t <= r.cost.max() * 1.3]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("cost $c$ (solo flight = 1)")
        ax.set_ylim(0, (cap if cap is not None else max(float(np.max(r.margin, initial=0)), 1e-3)) * 1.12)
        data[f"cost_N{n}"], data[f"margin_N{n}"], data[f"d_N{n}"] = r.cost, r.margin, r.d
        data[f"front_cost_N{n}"], data[f"front_margin_N{n}"] = r.cost[f], r.margin[f]
    axes[0].set_ylabel("margin $1-\\max|\\mu|$")
    axes[0].legend(loc="lower right", fontsize=10)
    cb = fig.colorbar(sc, ax=list(axes), shrink=0.9, pad=0.01)
    cb.set_label("gap $d$")
    return Plot(fig, data)


def gap_margin_fronts(results: dict, margins: dict) -> Plot:
    """Cost against gap margin (how far the gap may be misjudged), one panel per chain length.

    Parameters
    ----------
    results : ChainTradeoffs or mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff
    margins : mapping of int -> flapping_formations.beyond.tradeoff.GapMargins
        For the same chain lengths.

    Returns
    -------
    Plot
        Grey: the candidates off the front (root-found margin where refined, else the grid's upper
        bound); black: the Pareto front (root-found margins); cost on a log scale.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    ns = [n for n in results if n in margins]
    if not ns:
        raise ValueError("results and margins must share at least one chain length")
    fig, axes = plt.subplots(1, len(ns), figsize=(PAGE_WIDTH_IN * 0.95, 3.6), squeeze=False, sharey=True)
    axes = axes[0]
    data = {}
    for ax, n in zip(axes, ns):
        r, g = results[n], margins[n]
        f = g.front
        off = np.setdiff1d(np.arange(r.cost.size), f)
        known = np.where(g.exact, g.margin, g.upper)        # root-found where refined, else the grid's bound
        ax.scatter(r.cost[off], known[off], s=9, lw=0, color="0.7", zorder=2, label="off the front")
        ax.plot(r.cost[f], g.margin[f], "-o", color="k", ms=3.5, lw=1.3, zorder=3, label="Pareto front")
        ax.set_title(f"$N={n}$")
        ax.set_xscale("log")
        ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20) if r.cost.min() / 1.3 <= t <= r.cost.max() * 1.3]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("cost $c$ (solo flight = 1)")
        data[f"cost_N{n}"], data[f"gap_margin_upper_N{n}"] = r.cost, g.upper
        data[f"front_cost_N{n}"], data[f"front_gap_margin_N{n}"] = r.cost[f], g.margin[f]
    axes[0].set_ylabel("gap margin $\\delta$")
    axes[0].legend(loc="upper left", fontsize=10)
    return Plot(fig, data)


def tradeoff_along_gap(results: dict) -> Plot:
    """Cost (top) and margin (bottom) of every stable candidate against the gap, one column per chain length.

    Parameters
    ----------
    results : ChainTradeoffs or mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff

    Returns
    -------
    Plot
        Blue: all in phase; red: all out of phase; green: mixed sign sequences; black rings: the
        Pareto front.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    ns = list(results)
    fig, axes = plt.subplots(2, len(ns), figsize=(PAGE_WIDTH_IN * 0.95, 5.6), sharex=True, squeeze=False)
    data = {}
    for j, n in enumerate(ns):
        r = results[n]
        kind = r.strategies()
        for row, y in ((0, r.cost), (1, r.margin)):
            ax = axes[row, j]
            for k in ("mixed", "out-of-phase", "in-phase"):
                sel = kind == k
                if np.any(sel):
                    ax.plot(r.d[sel], y[sel], ".", ms=3.5, color=_kind_color(k))
            ax.plot(r.d[r.front], y[r.front], "o", mfc="none", mec="k", ms=6, mew=1.0)
        axes[0, j].axhline(1.0, color="0.4", lw=0.8)
        axes[0, j].set_title(f"$N={n}$")
        axes[1, j].set_xlabel("gap $d$")
        data[f"d_N{n}"], data[f"cost_N{n}"], data[f"margin_N{n}"] = r.d, r.cost, r.margin
        data[f"kind_N{n}"] = np.array([{"in-phase": 1, "out-of-phase": -1}.get(k, 0) for k in kind])
    axes[0, 0].set_ylabel("cost $c$")
    axes[1, 0].set_ylabel("margin $1-\\max|\\mu|$")
    handles = [Line2D([], [], ls="", marker="o", color=_kind_color("in-phase"), label="all in phase"),
               Line2D([], [], ls="", marker="o", color=_kind_color("out-of-phase"), label="all out of phase"),
               Line2D([], [], ls="", marker="o", color=_kind_color("mixed"), label="mixed signs"),
               Line2D([], [], ls="", marker="o", mfc="none", mec="k", label="Pareto front")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    return Plot(fig, data)


def margin_price(results: dict, *, n_margins: int = 400) -> Plot:
    """The price of stability: least extra cost (per cent of the cheapest stable chain's) for a margin of at least m.

    Parameters
    ----------
    results : ChainTradeoffs or mapping of int -> flapping_formations.beyond.tradeoff.ChainTradeoff
        One curve per chain length (read off its Pareto front).
    n_margins : int
        Margins sampled between 0 and each front's largest.

    Returns
    -------
    Plot
    """
    import matplotlib.pyplot as plt

    if not results:
        raise ValueError("results must hold at least one N -> ChainTradeoff entry; got an empty dict")
    if not isinstance(n_margins, (int, np.integer)) or n_margins < 2:
        raise ValueError(f"n_margins must be an integer >= 2; got {n_margins!r}")
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.62, 3.8))
    cmap = plt.get_cmap("viridis")
    data = {}
    for k, (n, r) in enumerate(results.items()):
        top = float(r.margin[r.front[-1]])
        m = np.linspace(0.0, top, n_margins)
        pct = 100 * r.premium(m) / r.cost[r.cheapest()]
        ax.step(m, pct, where="post", color=cmap(0.85 * k / max(1, len(results) - 1)), lw=2, label=f"$N={n}$")
        data[f"margin_N{n}"], data[f"extra_cost_percent_N{n}"] = m, pct
    ax.set_xlabel("required margin $m$")
    ax.set_ylabel("extra cost (% of the cheapest)")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left")
    return Plot(fig, data)


# -- passive chains -------------------------------------------------------------------------------
_BRANCH_COLORS = ("#1f5fbf", "#c8322d", "#2a8a4a", "#7a4fa0", "#b07a12")


def passive_peaks(survey, branch: int = 0) -> Plot:
    r"""Peak gap deviation down a passive chain and its timing (figure ``passive_chain_peaks``).

    Parameters
    ----------
    survey : flapping_formations.beyond.passive.BranchSurvey
        Runs of every widening on ``branch``, its transfer and averaged inverse transform.
    branch : int
        Which lattice branch (0: the tightest).

    Returns
    -------
    Plot
        (a) each follower's peak deviation over :math:`\epsilon` for every :math:`\epsilon`, the
        averaged theory's inverse transform (dashed) and :math:`\rho_{\max}^n n^{-1/2}` anchored at
        the window's first flyer (dotted); (b) the time of each peak.
    """
    import matplotlib.pyplot as plt

    runs, wt = survey.runs[branch], survey.transfers[branch]
    lin_peak, lin_time = survey.linear[branch]
    eps = survey.epsilons
    N = runs[0].peak.size + 1
    last = max(int(np.max(np.flatnonzero(np.isfinite(r.peak)), initial=0)) for r in runs) + 2
    n = np.arange(2, N + 1)
    keep = n <= last + 1
    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.98, 4.2))
    cols = plt.get_cmap("viridis")(np.linspace(0.1, 0.8, len(eps)))
    data = {"n": n[keep], "linear_averaged": lin_peak[keep] / eps[0]}
    for r, e, c in zip(runs, eps, cols):
        axes[0].semilogy(n[keep], r.peak[keep] / e, "o-", ms=3.5, color=c, label=f"nonlinear, $\\epsilon$ = {e:.0e}")
        axes[1].plot(n[keep], r.peak_time[keep], "o-", ms=3.5, color=c)
        data[f"peak_over_eps_{e:.0e}"], data[f"peak_time_{e:.0e}"] = r.peak[keep] / e, r.peak_time[keep]
    a = survey.window[0]
    ref = runs[0].peak[a - 2] / eps[0] * wt.rho_max ** (n - a) * np.sqrt(a / n)
    axes[0].semilogy(n[keep], lin_peak[keep] / eps[0], "k--", lw=1.4, label="averaged linear theory")
    axes[0].semilogy(n[keep], ref[keep], ":", color="0.3", lw=1.8, label=r"$\rho_{\max}^{\,n}\,n^{-1/2}$ (exact transfer)")
    axes[1].plot(n[keep], lin_time[keep], "k--", lw=1.4)
    data["rho_slope"] = ref[keep]
    axes[0].set_ylabel(r"peak $|d_n-d_n^{\rm lat}|\,/\,\epsilon$")
    axes[1].set_ylabel("time of the peak (periods)")
    axes[0].legend(fontsize=9.5)
    for ax, t in zip(axes, ("(a) peak deviation", "(b) when it peaks")):
        ax.set_xlabel("flyer $n$")
        ax.set_title(t, fontsize=11)
    return Plot(fig, data)


def flonon(run) -> Plot:
    r"""Gap deviation of every follower normalised by its own peak, in space and time (figure ``passive_chain_flonon``).

    ``run`` is a :class:`~flapping_formations.beyond.passive.ChainRun`; flyers whose run ended
    are left out, and time stops a few periods after the last peak.
    """
    import matplotlib.pyplot as plt

    ok = np.isfinite(run.peak) & (run.peak > 0)
    n = np.arange(2, run.peak.size + 2)[ok]
    t_stop = min(float(run.t[-1]), float(np.nanmax(run.peak_time[ok])) + 8.0)
    tk = run.t <= t_stop
    norm = run.deviation[ok][:, tk] / run.peak[ok][:, None]
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.9, 4.4))
    im = ax.pcolormesh(run.t[tk], n, norm, cmap="RdBu_r", vmin=-1, vmax=1, shading="nearest", rasterized=True)
    ax.plot(run.peak_time[ok], n, "k.", ms=4, label="peak")
    ax.set_xlabel("$t$ (periods)")
    ax.set_ylabel("flyer $n$")
    ax.legend(loc="lower right", fontsize=10)
    fig.colorbar(im, ax=ax).set_label(r"$(d_n-d_n^{\rm lat})\,/\,$peak$_n$")
    return Plot(fig, {"t": run.t[tk], **{f"dev_n{k}": row for k, row in zip(n, norm)}})


def wave_gains(transfers, labels) -> Plot:
    r"""Growth per flyer of a gap wave against its frequency, one curve pair per lattice (figure ``passive_chain_gain``).

    ``transfers`` are :class:`~flapping_formations.beyond.passive.WaveTransfer` (solid: exact
    :math:`\rho(\omega)`, dashed: averaged :math:`|H(i\omega)|`), ``labels`` their legend names.
    """
    import matplotlib.pyplot as plt

    if len(transfers) != len(labels):
        raise ValueError(f"labels must name every transfer: {len(transfers)} transfers, {len(labels)} labels")
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.75, 4.2))
    data = {"omega": transfers[0].omega}
    for k, (w, lab) in enumerate(zip(transfers, labels)):
        c = _BRANCH_COLORS[k % len(_BRANCH_COLORS)]
        ax.plot(w.omega, w.rho, color=c, lw=2, label=f"{lab}: exact $\\rho(\\omega)$")
        ax.plot(w.omega, w.gain_averaged, "--", color=c, lw=1.2, label=f"{lab}: averaged $|H|$")
        data[f"rho_{k}"], data[f"gain_averaged_{k}"] = w.rho, w.gain_averaged
    ax.axhline(1, color="0.5", lw=0.8)
    ax.set_xlim(0, np.pi)
    ax.set_xlabel(r"$\omega$ (rad per period)")
    ax.set_ylabel("growth per flyer")
    ax.legend(fontsize=9.5, ncol=1)
    return Plot(fig, data)


def separation_growth(scan, measured=None) -> Plot:
    r"""Where separation-preserving chains amplify and where they decay (figure ``separation_chain_growth``).

    ``scan`` is a :class:`~flapping_formations.beyond.passive.SeparationScan`; ``measured`` an
    optional list of ``(d, signs, growth)`` from nonlinear runs, drawn as open markers.
    """
    import matplotlib.pyplot as plt

    from .style import COLORS

    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.98, 3.9), sharex=True)
    data = {"d": scan.d}
    for i, (s, c) in enumerate(zip(scan.signs, (COLORS["in"], COLORS["out"]))):
        axes[0].semilogy(scan.d, scan.block[i], "o-", color=c, label=s)
        axes[1].plot(scan.d, scan.rho[i], "o-", color=c, label=f"{s}, linear $\\rho_{{\\max}}$")
        data[f"block_{s}"], data[f"rho_{s}"] = scan.block[i], scan.rho[i]
    for dd, s, g in measured or ():
        c = COLORS["in"] if s == "in-phase" else COLORS["out"]
        axes[1].plot([dd], [g], "s", mfc="none", mec=c, ms=10, mew=1.6)
    if measured:
        axes[1].plot([], [], "s", mfc="none", mec="0.3", ms=9, label="nonlinear runs")
        data["measured_d"] = np.array([m[0] for m in measured])
        data["measured_growth"] = np.array([m[2] for m in measured])
    axes[0].axhline(1, color="0.5", lw=0.8)
    axes[1].axhline(1, color="0.5", lw=0.8)
    axes[0].set_ylabel(r"blocks: $\max|\mu|$")
    axes[1].set_ylabel("growth per flyer (stable blocks)")
    axes[0].set_title("(a) stability of each block", fontsize=11)
    axes[1].set_title("(b) amplification down the chain", fontsize=11)
    for ax in axes:
        ax.set_xlabel("gap $d$")
        ax.legend(fontsize=9.5)
    return Plot(fig, data)


def separation_peaks(runs, labels, epsilon: float) -> Plot:
    r"""Peak deviation of each gap of separation-preserving chains (figure ``separation_chain_peaks``).

    ``runs`` are :class:`~flapping_formations.beyond.passive.ChainRun` (one panel each),
    ``labels`` their titles; peaks are divided by ``epsilon``.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(PAGE_WIDTH_IN * 0.98, 3.8), squeeze=False)
    data = {}
    for k, (r, lab) in enumerate(zip(runs, labels)):
        ax = axes[0, k]
        n = np.arange(2, r.peak.size + 2)
        ax.semilogy(n, r.peak / epsilon, "o-", ms=2.5, color=_BRANCH_COLORS[k % len(_BRANCH_COLORS)])
        ax.set_title(lab, fontsize=11)
        ax.set_xlabel("flyer $n$")
        data[f"peak_{k}"] = r.peak / epsilon
    axes[0, 0].set_ylabel(r"peak $|d_n-d|\,/\,\epsilon$")
    return Plot(fig, data)


def heterogeneous_growth(results: dict) -> Plot:
    r"""Growth per flyer of a small wave against the spread of the flyers (figure ``passive_chain_heterogeneous``).

    ``results`` maps a label to a :class:`~flapping_formations.beyond.passive.HeterogeneousGrowth`;
    each gets the members' growths (dots) and the mean with its 95 % interval (error bars).
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.75, 4.2))
    data = {}
    for k, (lab, hg) in enumerate(results.items()):
        c = _BRANCH_COLORS[k % len(_BRANCH_COLORS)]
        off = 0.01 * float(np.ptp(hg.sigma) or 1.0) * (k - (len(results) - 1) / 2)
        s = hg.sigma + off
        for i in range(s.size):
            ax.plot(np.full(hg.growth.shape[1], s[i]), hg.growth[i], ".", color=c, alpha=0.45, ms=6)
        iv = hg.interval
        ax.errorbar(s, iv.mean, yerr=[iv.mean - iv.low, iv.high - iv.mean], fmt="o-", color=c, capsize=4, lw=1.6,
                    label=f"{lab} (mean, 95 % interval)")
        data[f"sigma_{k}"], data[f"mean_{k}"], data[f"low_{k}"], data[f"high_{k}"] = hg.sigma, iv.mean, iv.low, iv.high
    ax.set_xlabel(r"spread $\sigma$ of the flyers ($e^{\sigma z_n}$)")
    ax.set_ylabel("growth per flyer")
    ax.legend(fontsize=9.5)
    return Plot(fig, data)


# -- passive chains: tables and sentences of results (Markdown for the page) ----------------------
def _md(text):
    from IPython.display import Markdown
    return Markdown(text)


def _outcome_text(r, n_flyers: int, t_end: float) -> str:
    if r.event is None:
        return f"all {n_flyers} flyers intact after {t_end:g} periods"
    t_ev, who, kind = r.event
    what = "closes (collision)" if str(kind) == "collision" else "doubles (break-up)"
    return f"flyer {who}'s gap {what} at $t={t_ev:.2f}$"


def branch_lattice_table(lattices, names):
    """Markdown table of lattice branches: spacing, flyer 2's gap, change down the chain, block stability."""
    rows = ["| lattice | flyer 2's mean gap | flyer 3 − flyer 2 | flyer 6 − flyer 5 | spacing (last flyer) "
            "| largest block $\\lvert\\mu\\rvert$ |", "|---|---|---|---|---|---|"]
    for x, nm in zip(lattices, names):
        g = x.mean_gap
        dd = [number(g[k] - g[k - 1], 2) if k < g.size else "—" for k in (2, 5)]
        rows.append(f"| {nm} | {g[1]:.6f} | {dd[0]} | {dd[1]} | {g[-1]:.6f} | {x.max_abs.max():.4f} |")
    return _md("\n".join(rows))


def chain_outcomes(survey, branch: int = 0):
    r"""Markdown table: how each run of one branch ended, and its largest peak over :math:`\epsilon`."""
    rows = ["| $\\epsilon$ | outcome | largest peak / $\\epsilon$ |", "|---|---|---|"]
    for r, e in zip(survey.runs[branch], survey.epsilons):
        N = r.peak.size + 1
        rows.append(f"| {number(e, 2)} | {_outcome_text(r, N, r.t_end)} | {number(np.nanmax(r.peak) / e, 3)} |")
    return _md("\n".join(rows))


def departure_text(survey, branch: int = 0, tolerance: float = 0.1):
    """Sentence: at which flyer each larger widening leaves the linear run by more than ``tolerance``."""
    runs, eps = survey.runs[branch], survey.epsilons
    gap = float(survey.spacing[branch])
    parts = []
    for r, e in zip(runs[1:], eps[1:]):
        rel = np.abs(r.peak / e / (runs[0].peak / eps[0]) - 1)
        bad = np.flatnonzero(~(rel < tolerance))
        if bad.size:
            f = int(bad[0]) + 2
            parts.append(f"for $\\epsilon$ = {number(e, 2)} at flyer {f}, where the flyer before peaks at "
                         f"{r.peak[f - 3] / gap:.2f} of the gap")
    return _md("; ".join(parts) if parts else "no run leaves the linear one")


def branch_table(survey, names):
    """Markdown table of every branch, one column each: spacing, measured and predicted growth, wave speed, longest chain.

    The branches are the columns (the quantities the rows), so that the table keeps to the page column
    however many theories it compares; a theory's cell gives its growth per flyer and its difference from
    the measured one in per cent.
    """
    g, ex, av, inv = survey.growth(), survey.predicted(), survey.predicted(averaged=True), survey.linear_growth()
    ppf, lg = survey.periods_per_flyer(), survey.longest()
    k_all = range(len(names))

    def theory(p):
        return [f"{p[k]:.4f} ({100 * (p[k] / g[k] - 1):+.1f} %)" for k in k_all]

    def longest(k):
        r = survey.runs[k][-1]
        return f"{lg[k]}" + ("" if r.event is None else f" (flyer {r.event[1]}: {r.event[2]})")

    body = [("spacing", [f"{survey.spacing[k]:.4f}" for k in k_all]),
            ("growth per flyer, measured", [f"**{g[k]:.4f}**" for k in k_all]),
            ("exact $\\rho_{\\max}$ + spreading", theory(ex)), ("averaged + spreading", theory(av)),
            ("averaged, inverse transform", theory(inv)), ("periods per flyer", [f"{ppf[k]:.3f}" for k in k_all]),
            ("longest cohesive chain", [longest(k) for k in k_all])]
    rows = ["| lattice | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    rows += [f"| {what} | " + " | ".join(cells) + " |" for what, cells in body]
    return _md("\n".join(rows))


def collision_check(runs, min_gaps, steps):
    """Markdown table: the same run at two step sizes, its outcome and the smallest gap of the flyers near the end."""
    rows = ["| steps per period | outcome | intact flyers | smallest gap of the last intact flyer and the next |",
            "|---|---|---|---|"]
    for r, gm, M in zip(runs, min_gaps, steps):
        k = r.n_intact
        near = ", ".join(f"{gm[j - 2]:.4f} (flyer {j})" for j in (k, k + 1) if 2 <= j <= gm.size + 1)
        rows.append(f"| {M} | {_outcome_text(r, r.peak.size + 1, r.t_end)} | {k} | {near} |")
    return _md("\n".join(rows))


def separation_regions(scan):
    """Sentence: the gaps (per sign) where separation-preserving chains amplify, and where they do not."""
    parts = []
    for i, s in enumerate(scan.signs):
        amp = [f"{d:g}" for d, m in zip(scan.d, scan.amplifies[i]) if m]
        dec = [f"{d:g} (ρ = {r:.3f})" for d, m, r in zip(scan.d, scan.decays[i], scan.rho[i]) if m]
        txt = f"{s}, amplifying at $d$ = {', '.join(amp) if amp else 'none'}"
        txt += f", not amplifying at $d$ = {', '.join(dec)}" if dec else ""
        parts.append(txt)
    return _md("; ".join(parts))


def separation_run_summary(cases, measured, runs):
    """Sentence: the measured growth per flyer of each separation-preserving run, and how it ended."""
    parts = []
    for (d, s), (_, _, g), r in zip(cases, measured, runs):
        end = "" if r.event is None else f", flyer {r.event[1]}'s gap {r.event[2]} at $t={r.event[0]:.1f}$"
        parts.append(f"{s} at $d={d:g}$ {'grows' if g > 1 else 'decays'} by {g:.3f} per flyer{end}")
    return _md("; ".join(parts))


def heterogeneous_summary(results):
    """Sentence: mean growth per flyer with its 95 % interval at each spread, for each kind of difference."""
    name = {"gamma": "masses ($\\gamma_n$)", "amplitude": "amplitudes"}
    parts = []
    for kind, hg in results.items():
        iv = hg.interval
        vals = ", ".join(f"{iv.mean[i]:.3f} [{iv.low[i]:.3f}, {iv.high[i]:.3f}] at σ = {s:g}"
                         if np.isfinite(iv.low[i]) else f"{iv.mean[i]:.3f} at σ = {s:g}"
                         for i, s in enumerate(hg.sigma))
        lost = int(hg.lost.sum())
        parts.append(f"With unequal {name.get(kind, kind)} the mean growth per flyer is {vals}"
                     + (f" ({lost} chains without a lattice or ended early)" if lost else "") + ".")
    return _md(" ".join(parts))


def heterogeneous_verdict(lower: dict):
    """Sentence: whether unequal flyers lowered the growth per flyer (``lower``: kind -> interval below the equal chain)."""
    name = {"gamma": "unequal masses", "amplitude": "unequal amplitudes"}
    yes = [name.get(k, k) for k, v in lower.items() if v]
    if not yes:
        return _md("**In this model, variability among the flyers does not suppress the amplification of the "
                   "wave about their own lattice** at the spreads tried (no 95 % interval lies below the equal "
                   "chain's growth): here the model disagrees with the experiments.")
    return _md(f"**In this model, {' and '.join(yes)} lower the growth per flyer** (the 95 % interval at the largest "
               "spread lies below the equal chain's growth), as in the experiments; "
               + ("the other kind of difference does not." if len(yes) < len(lower) else "both kinds do."))
