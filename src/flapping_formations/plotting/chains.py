"""Figures and tables of whole chains (the chains and equilibria chapters).

Each function takes what a chapter computed -- block multipliers along a chain, sign selections,
nonlinear chain runs, equilibrium branches and emergent periodic orbits -- and returns a
:class:`~flapping_formations.plotting.style.Plot`, a numbered table
(:func:`flapping_formations.plotting.tables.table`) or a sentence of MyST Markdown for a glued value.
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import COLORS, Plot
from .tables import table

__all__ = ["block_multipliers", "chain_vs_pair_table", "criterion_agreement", "sign_selection_table", "perturbed_chain", "chain_growth",
           "growth_text", "emergent_branches", "harmonics_text", "emergent_root_table", "emergent_run", "emergent_trend_table",
           "period_mean_gaps_text"]

PHASES = ("in-phase", "out-of-phase")


def _markdown(rows):
    from IPython.display import Markdown
    return Markdown("\n".join(rows))


def _ramp(cmap, i: int, n: int):
    """Colour ``i`` of ``n`` curves along ``cmap``, from 0.1 to 0.9 of its range."""
    return cmap(0.1 + 0.8 * i / max(1, n - 1))


def block_multipliers(sweeps: dict) -> Plot:
    r"""Largest Floquet multiplier of every follower's block against the gap (figure ``chain_multipliers``).

    Parameters
    ----------
    sweeps : dict of str -> sequence of flapping_formations.analysis.floquet.BlockSweep
        By sign pattern (``'in-phase'``, ``'out-of-phase'``): the blocks of followers 2, 3, ... on one
        gap grid; the first (follower 2) is the pair's, drawn black.

    Returns
    -------
    Plot
        One panel per sign pattern, :math:`\max|\mu|` on a log scale, the stability limit dashed.
    """
    import matplotlib.pyplot as plt

    titles = {"in-phase": r"in phase, $\sigma_n=+1$", "out-of-phase": r"out of phase, $\sigma_n=(-1)^{n+1}$"}
    if not sweeps or any(s not in titles for s in sweeps) or any(len(b) == 0 for b in sweeps.values()):
        raise ValueError(f"sweeps must map some of {sorted(titles)} to block sweeps; got {sorted(sweeps)}")
    first = next(iter(sweeps.values()))
    d = first[0].d
    fig, axes = plt.subplots(1, len(sweeps), figsize=(11, 4.2), sharey=True, squeeze=False)
    axes = axes[0]
    cmap = plt.get_cmap("viridis")
    data = {"d": d}
    for ax, (s, blocks) in zip(axes, sweeps.items()):
        last = max(b.n for b in blocks)
        for k, b in enumerate(blocks):
            col = "k" if b.n == 2 else cmap(0.15 + 0.75 * (k - 1) / max(1, last - 3))
            ax.semilogy(d, b.max_abs, color=col, lw=2.2 if b.n == 2 else 1.2,
                        label=f"$n={b.n}$" + (" (pair)" if b.n == 2 else ""))
            data[f"maxmu_{s}_n{b.n}"] = b.max_abs
        ax.axhline(1, color="0.3", lw=0.8, ls="--")
        ax.set_title(titles[s])
        ax.set_xlabel("$d$")
    axes[0].set_ylabel(r"$\max|\mu|$ of follower $n$'s block")
    axes[-1].legend(loc="upper right", ncol=2, fontsize=10.5)
    return Plot(fig, data)


def _bands(bands) -> str:
    return ", ".join(f"({a:.2f}, {b:.2f})" for a, b in bands) or "none"


def chain_vs_pair_table(sweeps: dict, intervals, *, name: str, caption: str):
    r"""Numbered table, per sign pattern: the gaps where the pair's verdict and the whole chain's differ.

    Parameters
    ----------
    sweeps : dict of str -> sequence of flapping_formations.analysis.floquet.BlockSweep
        As for :func:`block_multipliers` (the first block of each is the pair's).
    intervals : callable
        ``intervals(x, mask, endpoints="samples")`` -> list of (lo, hi), the sampled intervals of ``x``
        where ``mask`` holds (:func:`flapping_formations.analysis.separation.intervals_where`).

    Returns
    -------
    The table: gaps where the pair is stable but some follower is not, and where the pair is unstable
    but some follower is stable.
    """
    rows = ["| strategy | gaps where the pair is stable but some follower $n\\le N$ is not | gaps where the pair is "
            "unstable but some follower is stable |", "|---|---|---|"]
    for s, blocks in sweeps.items():
        d, m = blocks[0].d, np.array([b.max_abs for b in blocks])
        pair = m[0] < 1
        pair_only = intervals(d, pair & ~np.all(m < 1, axis=0), endpoints="samples")
        chain_only = intervals(d, ~pair & np.any(m[1:] < 1, axis=0), endpoints="samples")
        rows.append(f"| {s} | {_bands(pair_only)} | {_bands(chain_only)} |")
    return table(rows, name=name, caption=caption)


def criterion_agreement(tests, threshold: float = 0.1) -> dict:
    r"""How often the small-:math:`\gamma` criterion's sign gives the exact Floquet verdict, over the blocks
    whose :math:`|S_n|` exceeds ``threshold``: ``{"agree": ..., "far": ...}`` (counts).

    ``tests`` is a sequence of (:class:`~flapping_formations.analysis.floquet.ChainCriterion`,
    :class:`~flapping_formations.analysis.floquet.ChainStability`) pairs of the same chains.
    """
    agree = far = 0
    for crit, stab in tests:
        S = crit.criterion
        mask = np.abs(S) > threshold
        agree += int(np.sum(((S > 0) == stab.stable)[mask]))
        far += int(np.sum(mask))
    return {"agree": agree, "far": far}


def sign_selection_table(selections, uniform: dict, *, name: str, caption: str):
    r"""Numbered table: signs chosen flyer by flyer against the uniform strategies, at several gaps.

    Parameters
    ----------
    selections : sequence of flapping_formations.analysis.strategies.SignSelection
        One per gap.
    uniform : dict of str -> sequence of (ChainStability, SeparationFlapping)
        By sign pattern (``'in-phase'``, ``'out-of-phase'``), the uniform chain at each gap of ``selections``.

    The energy is the followers' mean :math:`\overline{V_n^2}`, the margin :math:`1-\max_n\max|\mu_n|`.
    """
    rows = ["| $d$ | selected signs $\\sigma_2\\ldots\\sigma_N$ | energy | margin | in phase: energy / margin | "
            "out of phase: energy / margin |", "|---|---|---|---|---|---|"]
    for i, sel in enumerate(selections):
        cells = []
        for s in ("in-phase", "out-of-phase"):
            c, flap = uniform[s][i]
            cells.append(f"{np.mean(flap.rms()[1:] ** 2):.3f} / {c.margin:+.3f}")
        sg = "".join("+" if v > 0 else "−" for v in sel.signs[1:])
        flag = "" if sel.all_stable else " (no stable choice for some flyer)"
        rows.append(f"| {sel.d:g} | `{sg}`{flag} | {np.mean(sel.rms[1:] ** 2):.3f} | {1 - sel.max_abs.max():+.3f} | "
                    f"{cells[0]} | {cells[1]} |")
    return table(rows, name=name, caption=caption)


def _deviations(runs: dict, d: float):
    """Whole-period times and the deviation from ``d`` of the perturbed gap, per perturbed flyer."""
    out = {}
    for n, run in runs.items():
        tt = np.arange(0, np.floor(run.t_end) + 1)
        out[n] = tt, np.abs(run.gaps(tt)[n - 2] - d)
    return out


def chain_growth(runs: dict, d: float, t_fit: float = 7.0) -> dict:
    r"""Growth per period of each perturbed gap: :math:`e^{a}` of the least-squares slope :math:`a` of
    :math:`\log|d_n-d|` over the whole periods :math:`0\le t\le` ``t_fit``.  ``runs`` maps the perturbed
    flyer n to its run (see :func:`perturbed_chain`)."""
    growth = {}
    for n, (tt, dev) in _deviations(runs, d).items():
        fit = tt <= t_fit
        growth[n] = float(np.exp(np.polyfit(tt[fit], np.log(dev[fit]), 1)[0]))
    return growth


def growth_text(runs: dict, stability, d: float):
    """``flyer n: growth vs multiplier; ...`` for each perturbed flyer, from :func:`chain_growth` and the
    blocks of ``stability`` (a :class:`~flapping_formations.analysis.floquet.ChainStability`); an
    :class:`IPython.display.Markdown`, to be glued."""
    return _markdown(["; ".join(f"flyer {n}: {g:.3f} vs {stability.max_abs[n - 2]:.3f}"
                                for n, g in chain_growth(runs, d).items())])


def perturbed_chain(runs: dict, stability, d: float, kick: float) -> Plot:
    r"""Nonlinear chain runs with one gap perturbed against the growth its block predicts (figure
    ``chain_nonlinear_check``).

    Parameters
    ----------
    runs : dict of int -> flapping_formations.solvers.simulation.SimulationResult
        Flyer n -> the run in which its gap started at ``d + kick``.
    stability : flapping_formations.analysis.floquet.ChainStability
        The chain's blocks (``max_abs[n - 2]`` is flyer n's).
    d, kick : float
        The design gap and the initial perturbation.

    Returns
    -------
    Plot
        :math:`|d_n(t)-d|` at whole periods (markers) and :math:`\text{kick}\cdot\max|\mu_n|^t` (dotted).
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    data = {}
    for n, (tt, dev) in _deviations(runs, d).items():
        ax.semilogy(tt, dev, "o-", ms=3.5, label=f"gap of flyer {n} perturbed")
        ax.semilogy(tt, kick * stability.max_abs[n - 2] ** tt, ":", color=ax.lines[-1].get_color())
        data[f"t_flyer{n}"], data[f"dev_flyer{n}"] = tt, dev
    ax.set_xlabel("$t$ (whole periods)")
    ax.set_ylabel(r"$|d_n(t)-d|$")
    ax.legend(fontsize=10.5)
    return Plot(fig, data)


def emergent_branches(branches: dict, flapping, *, d_max: float) -> Plot:
    r"""The equilibrium branches :math:`d^*(\chi)` and the flapping that holds one of them (figure
    ``EmergentEquilibriumDistances``).

    Parameters
    ----------
    branches : dict of str -> flapping_formations.analysis.equilibria.EquilibriumBranches
        By phase (``'in-phase'``, ``'out-of-phase'``), on the same grid of :math:`\chi`.
    flapping : flapping_formations.model.laws.SeparationFlapping
        The separation-preserving flapping at the marked root (its ``d`` and ``chi`` are the square
        of panel (a); its leader's :math:`\gamma` is named in panel (b)).
    d_max : float
        Largest gap searched (panel (a) shows up to ``d_max + 1``).

    Returns
    -------
    Plot
        (a) branches, solid where the mean interaction thrust restores, dotted where not;
        (b) :math:`V_n(t)` over two periods.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    blue, red = COLORS["in"], COLORS["out"]
    chis = branches[PHASES[0]].chi
    chi, d_star, n_flyers = flapping.chi, flapping.d, flapping.n_flyers
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    ax = axes[0]
    data = {"chi": chis}
    for ph, col in ((PHASES[0], blue), (PHASES[1], red)):
        D, R = branches[ph].d_star, branches[ph].restoring
        for j in range(D.shape[1]):
            ax.plot(chis, np.where(R[:, j], D[:, j], np.nan), "-", color=col, lw=1.8)
            ax.plot(chis, np.where(~R[:, j], D[:, j], np.nan), ":", color=col, lw=1.5)
            data[f"d_{ph}_{j}"], data[f"restoring_{ph}_{j}"] = D[:, j], R[:, j]
    ax.plot([chi], [d_star], "ks", ms=7)
    ax.set_xscale("log")
    ax.set_xlabel(r"$\chi$")
    ax.set_ylabel(r"$d^*$")
    ax.set_ylim(0, d_max + 1.0)
    ax.legend(handles=[Line2D([], [], color=blue, label="in phase"), Line2D([], [], color=red, label="out of phase"),
                       Line2D([], [], color="k", label="stable"), Line2D([], [], color="k", ls=":", label="unstable"),
                       Line2D([], [], color="k", marker="s", ls="", label=f"$d^*={d_star:.3f}$")],
              loc="upper center", fontsize=10.5, ncol=3, handlelength=1.6, columnspacing=1.0)   # two rows: fits the panel
    ax.set_title(r"(a) roots of $\cos 2\pi d^*=\pm\frac{1}{2} e^{-d^*/\chi}$", fontsize=11)
    ax = axes[1]
    t = np.linspace(0, 2, 400)
    V = flapping.V(t)
    cmap = plt.get_cmap("viridis")
    ax.plot(t, V[0], color=COLORS["leader"], lw=3, label="$n=1$ (leader)")
    for n in range(2, n_flyers + 1):
        ax.plot(t, V[n - 1], color=_ramp(cmap, n - 2, n_flyers - 1), lw=1.3, label=f"$n={n}$")
        data[f"V{n}"] = V[n - 1]
    data["t"] = t
    ax.set_xlabel("$t$")
    ax.set_ylabel("$V_n(t)$")
    ax.legend(fontsize=10.5, ncol=3, loc="lower left")
    ax.set_title(f"(b) gap enforced at $d^*$, $\\gamma={flapping.leader.gamma:g}$, $\\chi={chi:g}$", fontsize=11)
    ax.set_ylim(-1.6, 1.3)
    return Plot(fig, data)


def harmonics_text(flapping):
    """The first-harmonic amplitude and phase (rad) of every flyer's :math:`V_n`, as one MyST list
    ``$n=1$: 1.000, +0.000 rad, ...`` (an :class:`IPython.display.Markdown`, to be glued)."""
    c = flapping.fourier(1)[:, 1]
    amp, ph = 2 * np.abs(c), np.angle(c)
    return _markdown([", ".join(f"$n={n + 1}$: {amp[n]:.3f}, {ph[n]:+.3f} rad" for n in range(flapping.n_flyers))])


def emergent_root_table(spacings, orbits):
    r"""Unnumbered Markdown table (an :class:`IPython.display.Markdown`) of the roots of the averaged condition against the exact periodic orbits there.

    Parameters
    ----------
    spacings : sequence of flapping_formations.analysis.equilibria.EquilibriumSpacings
        The roots at one :math:`\chi`, one entry per phase.
    orbits : sequence of sequence of flapping_formations.analysis.equilibria.EmergentOrbit
        For each entry of ``spacings``, the orbit found from each of its roots.
    """
    rows = ["| phase | $d^*$ | restoring slope | $S>0$ | orbit mean gap | orbit $\\max\\lvert\\mu\\rvert$ |",
            "|---|---|---|---|---|---|"]
    for r, orb in zip(spacings, orbits):
        if len(orb) != len(r.d_star):
            raise ValueError(f"orbits must hold one orbit per root: {len(orb)} orbits for {len(r.d_star)} roots "
                             f"of the {r.phase} condition")
        for ds, rest, sst, o in zip(r.d_star, r.restoring, r.S_stable, orb):
            rows.append(f"| {r.phase} | {ds:.4f} | {'yes' if rest else 'no'} | {'yes' if sst else 'no'} | "
                        f"{o.mean_gap:.4f} | {np.max(np.abs(o.multipliers)):.3f} |")
    return _markdown(rows)


def _run_gaps(run):
    """Times (40 samples per period) and gaps of a run, and the mask of its last whole period."""
    tt = np.linspace(0, run.t_end, int(40 * run.t_end) + 1)
    return tt, run.gaps(tt), (tt >= run.t_end - 1) & (tt < run.t_end)


def emergent_run(run, orbit, trend, d_star: float) -> Plot:
    r"""A formation flapping :math:`\cos2\pi t` against the averaged root and the exact orbit, and the
    orbit's distance from the root as :math:`\gamma\to0` (figure ``emergent_gap_simulation``).

    Parameters
    ----------
    run : flapping_formations.solvers.simulation.SimulationResult
        The full model's run.
    orbit : flapping_formations.analysis.equilibria.EmergentOrbit
        Flyer 2's periodic orbit behind the same leader (its ``gamma``, ``chi`` title panel (a)).
    trend : sequence of flapping_formations.analysis.equilibria.EmergentOrbit
        Orbits for decreasing :math:`\gamma` (panel (b)).
    d_star : float
        The root of the averaged condition.
    """
    import matplotlib.pyplot as plt

    tt, G, _ = _run_gaps(run)
    gammas = [o.gamma for o in trend]
    diffs = np.array([abs(o.mean_gap - d_star) for o in trend])
    n_flyers = run.n_flyers
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    cmap = plt.get_cmap("viridis")
    for n in range(2, n_flyers + 1):
        ax.plot(tt, G[n - 2], color=_ramp(cmap, n - 2, n_flyers - 1), lw=1.2, label=f"$d_{n}(t)$")
    ax.axhline(d_star, color="k", ls="--", lw=1, label=f"root $d^*={d_star:.4f}$")
    ax.axhline(orbit.mean_gap, color="k", ls=":", lw=1.2, label=f"periodic orbit, mean {orbit.mean_gap:.4f}")
    ax.set_xlabel("$t$")
    ax.set_ylabel("gap")
    ax.legend(fontsize=10.5, loc="upper right")
    ax.set_title(f"(a) prescribed $\\cos 2\\pi t$, $\\gamma={orbit.gamma:g}$, $\\chi={orbit.chi:g}$", fontsize=11)
    ax = axes[1]
    ax.loglog(gammas, diffs, "o-", color=COLORS["in"], label=r"$|\bar d_{\rm orbit}-d^*|$")
    ax.loglog(gammas, diffs[-1] * np.array(gammas) / gammas[-1], "k:", label=r"$\propto\gamma$")
    ax.set_xlabel(r"$\gamma$")
    ax.set_ylabel("difference")
    ax.legend(fontsize=10.5)
    ax.set_title("(b) equilibrium gap minus the averaged root", fontsize=11)
    return Plot(fig, {"t": tt, **{f"d{n}": G[n - 2] for n in range(2, n_flyers + 1)},
                      "gamma_trend": gammas, "difference": diffs})


def period_mean_gaps_text(run):
    """Each gap's mean over the run's last whole period, as one MyST list ``$d_2$ = 1.216..., ...``
    (an :class:`IPython.display.Markdown`, to be glued)."""
    tt, G, tail = _run_gaps(run)
    return _markdown([", ".join(f"$d_{n}$ = {np.mean(G[n - 2, tail]):.6f}" for n in range(2, run.n_flyers + 1))])


def emergent_trend_table(trend, R, d_star: float):
    r"""Unnumbered Markdown table (an :class:`IPython.display.Markdown`) of the exact orbits for decreasing :math:`\gamma`: :math:`R`, mean gap, its
    distance from the root ``d_star``, mean delay and largest multiplier.  ``R`` holds the leader's
    speed amplitude for each orbit of ``trend``."""
    if len(R) != len(trend):
        raise ValueError(f"R must hold one amplitude per orbit: {len(R)} for {len(trend)} orbits")
    rows = ["| $\\gamma$ | $R$ | orbit mean gap | $-$ root | mean delay $\\overline{t-s}$ | $\\max\\lvert\\mu\\rvert$ |",
            "|---|---|---|---|---|---|"]
    rows += [f"| {o.gamma:g} | {r:.4f} | {o.mean_gap:.6f} | {number(o.mean_gap - d_star, 2)} | {o.delay_mean:.6f} | "
             f"{np.max(np.abs(o.multipliers)):.4f} |" for r, o in zip(R, trend)]
    return _markdown(rows)
