r"""Figures and tables of the solo flyer (the solo-flyer chapter): solved leaders against their approximations.

Each function takes solved :class:`~flapping_formations.model.leader.Leader` objects (each knows its
:math:`\gamma`), initial-value solutions (:class:`~flapping_formations.analysis.solo.LeaderTransient`)
and the approximations to compare with, handed in as callables ``f(t, gamma)`` by the chapter (the
asymptotic formulas of :mod:`flapping_formations.analysis.asymptotics`, which this layer does not
import), and returns a :class:`~flapping_formations.plotting.style.Plot`, a numbered table
(:func:`flapping_formations.plotting.tables.table`) or MyST Markdown.
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import COLORS, Plot
from .tables import table

__all__ = ["leader_table", "speed_approximations", "approximation_errors_table", "convergence", "spectrum",
           "transients", "transient_table", "transient_gains_text", "earlier_time_comparison", "earlier_time_table"]

# line style, colour and width of the approximations of figure U1velocities, in the order given
_APPROX_STYLES = ((":", "0.35", 1.6), (":", COLORS["in"], 1.8), ("--", COLORS["out"], 1.4), (":", "k", 1.4))


def _markdown(rows):
    from IPython.display import Markdown
    return Markdown("\n".join(rows))


def _check_approximations(approximations: dict, at_most: int | None = None):
    if not approximations or not all(callable(f) for f in approximations.values()):
        raise ValueError(f"approximations must map labels to callables f(t, gamma); got {approximations!r}")
    if at_most is not None and len(approximations) > at_most:
        raise ValueError(f"approximations must hold at most {at_most} entries (one line style each); "
                         f"got {len(approximations)}")


def leader_table(leaders):
    r"""Unnumbered Markdown table (an :class:`IPython.display.Markdown`) of solved leaders: :math:`\gamma`,
    Chebyshev panels, :math:`U_1(0)`, the mean speed and the extremes of :math:`U_1` (sampled on half a period,
    its period)."""
    rows = ["| $\\gamma$ | panels | $U_1(0)$ | mean speed $\\bar U$ | $\\min U_1$ | $\\max U_1$ |", "|---|---|---|---|---|---|"]
    for L in leaders:
        u = L.U(np.linspace(0, 0.5, 4001))
        rows.append(f"| {L.gamma:g} | {L.n_panels} | {L.U0:.12f} | {L.mean_speed:.12f} | {u.min():.6f} | {u.max():.6f} |")
    return _markdown(rows)


def speed_approximations(leaders, t, approximations: dict) -> Plot:
    r"""The solo flyer's speed over one period against its approximations, one panel per leader (figure
    ``U1velocities``).

    Parameters
    ----------
    leaders : sequence of Leader
    t : array
        Times of one period.
    approximations : dict of str -> callable
        Legend label -> ``f(t, gamma)`` (at most four, drawn in the order given).

    Returns
    -------
    Plot
        Thick grey: the periodic orbit; the approximations dotted and dashed; one legend below.
    """
    import matplotlib.pyplot as plt

    _check_approximations(approximations, len(_APPROX_STYLES))
    fig, axes = plt.subplots(1, len(leaders), figsize=(11, 3.6), sharex=True)
    axes = np.atleast_1d(axes)
    data = {"t": t}
    for ax, L in zip(axes, leaders):
        U = L.U(t)
        ax.plot(t, U, color="0.6", lw=4, label="numerical")
        for (label, f), (ls, col, lw) in zip(approximations.items(), _APPROX_STYLES):
            ax.plot(t, f(t, L.gamma), ls, color=col, lw=lw, label=label)
        ax.set_title(f"$\\gamma = {L.gamma:g}$")
        ax.set_xlabel("$t$")
        data[f"U_gamma{L.gamma:g}"] = U
    axes[0].set_ylabel("$U_1(t)$")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3)
    return Plot(fig, data)


def approximation_errors_table(leaders, t, approximations: dict, *, name: str, caption: str):
    r"""Numbered table: the largest error :math:`\max_t|f(t,\gamma)-U_1|` of each approximation (columns, headed
    by the keys of ``approximations``) for each leader (rows)."""
    _check_approximations(approximations)
    rows = ["| $\\gamma$ | " + " | ".join(approximations) + " |", "|---" * (len(approximations) + 1) + "|"]
    for L in leaders:
        U = L.U(t)
        rows.append(f"| {L.gamma:g} | " + " | ".join(number(np.max(np.abs(f(t, L.gamma) - U)), 3)
                                                    for f in approximations.values()) + " |")
    return table(rows, name=name, caption=caption)


def convergence(leaders, approximations: dict, mean_correction) -> Plot:
    r"""Largest error of the small-:math:`\gamma` approximations against :math:`\gamma`, with fitted slopes
    (figure ``solo_convergence``).

    Parameters
    ----------
    leaders : sequence of Leader
        Increasing :math:`\gamma`.
    approximations : dict of str -> callable
        Label -> ``f(t, gamma)``; the error is the largest over half a period (801 samples).
    mean_correction : callable
        ``C(gamma)``: the error of the mean speed, :math:`|\bar U-1-C(\gamma)|`, is drawn as ``"mean speed"``.

    Returns
    -------
    Plot
        Log-log errors, the least-squares slope of each in its legend label.
    """
    import matplotlib.pyplot as plt

    _check_approximations(approximations, 3)
    gs = np.array([L.gamma for L in leaders])
    tt = np.linspace(0, 0.5, 801)
    errs = {k: [] for k in [*approximations, "mean speed"]}
    for L in leaders:
        U = L.U(tt)
        for k, f in approximations.items():
            errs[k].append(np.max(np.abs(f(tt, L.gamma) - U)))
        errs["mean speed"].append(abs(L.mean_speed - 1 - mean_correction(L.gamma)))
    fig, ax = plt.subplots(figsize=(6, 4))
    for (k, v), mk in zip(errs.items(), "osD^"):
        slope = np.polyfit(np.log(gs), np.log(v), 1)[0]
        ax.loglog(gs, v, mk + "-", label=f"{k}: slope {slope:.2f}")
    ax.set_xlabel(r"$\gamma$")
    ax.set_ylabel("largest error")
    ax.legend()
    return Plot(fig, {"gamma": gs, **{k: np.array(v) for k, v in errs.items()}})


def spectrum(leaders, k_max: int, n_samples: int = 2 ** 14) -> Plot:
    r"""Magnitudes of the Fourier coefficients of :math:`U_1` (period 1/2) for each leader (figure ``U1FFT``).

    (a) log :math:`y`, all :math:`k\le` ``k_max``; (b) log-log, :math:`k\ge1`.  Coefficients below
    :math:`10^{-18}` are drawn at :math:`10^{-18}`; the data holds them as computed.
    """
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    k = np.arange(k_max + 1)
    data = {"k": k}
    cmap = plt.get_cmap("viridis")
    for i, L in enumerate(leaders):
        c = np.abs(L.U_fourier(k_max, period=0.5, n_samples=n_samples))
        col = cmap(0.8 * i / max(1, len(leaders) - 1))   # viridis up to green: the yellow end is pale on white
        ax1.semilogy(k, np.maximum(c, 1e-18), "o-", ms=3, color=col, label=f"$\\gamma = {L.gamma:g}$")
        ax2.loglog(k[1:], np.maximum(c[1:], 1e-18), "o-", ms=3, color=col, label=f"$\\gamma = {L.gamma:g}$")
        data[f"abs_U_hat_gamma{L.gamma:g}"] = c
    for ax in (ax1, ax2):
        ax.set_xlabel("$k$")
        ax.set_ylabel(r"$|\hat U_1^k|$")
    ax1.set_title("(a) logarithmic $y$")
    ax2.set_title("(b) log–log, $k\\geq1$")
    ax1.set_ylim(1e-17, 3)
    ax1.legend(fontsize=10.5)
    return Plot(fig, data)


_TRANSIENT_COLORS = (COLORS["in"], COLORS["out"], "0.3", "g")


def _transient_deviations(leaders, runs, t):
    """(leader, run, deviation from the periodic orbit at ``t``) for every run of every leader."""
    if len(runs) != len(leaders) or any(len(r) != 2 for r in runs):
        raise ValueError("runs must hold, for each leader, two LeaderTransient runs (started at rest speed and at "
                         f"the first-order value); got {[len(r) for r in runs]} runs for {len(leaders)} leaders")
    return [(L, sol, np.abs(sol.U(t) - L.U(t))) for L, pair in zip(leaders, runs) for sol in pair]


def transients(leaders, runs, t) -> Plot:
    r"""Distance of initial-value solutions from the periodic orbit (figure ``solo_transient``).

    Parameters
    ----------
    leaders : sequence of Leader
        At most four.
    runs : sequence of pairs of flapping_formations.analysis.solo.LeaderTransient
        For each leader, the run started at :math:`U_1(0)=1` (solid) and the one started at the
        first-order value :math:`1+R\cos\varphi` (dashed).
    t : array
        Times of the comparison.
    """
    import matplotlib.pyplot as plt

    if len(leaders) > len(_TRANSIENT_COLORS):
        raise ValueError(f"leaders must be at most {len(_TRANSIENT_COLORS)} (one colour each); got {len(leaders)}")
    fig, ax = plt.subplots(figsize=(7, 4))
    data = {"t": t}
    for i, (L, sol, dev) in enumerate(_transient_deviations(leaders, runs, t)):
        ls, lab = ("-", "$U_1(0)=1$") if i % 2 == 0 else ("--", "$U_1(0)=1+R\\cos\\varphi$")
        ax.semilogy(t, np.maximum(dev, 1e-16), ls, color=_TRANSIENT_COLORS[i // 2], label=f"$\\gamma={L.gamma:g}$, {lab}")
        data[f"dev_gamma{L.gamma:g}_U0_{sol.U0:.6f}"] = dev
    ax.set_xlabel("$t$")
    ax.set_ylabel(r"$|U_1(t)-U_1^{\rm periodic}(t)|$")
    ax.legend(fontsize=10.5)
    return Plot(fig, data)


def _transient_rows(leaders, runs, t, t_late: float):
    return [(L.gamma, sol.U0, dev[0], dev[np.searchsorted(t, t_late)])
            for L, sol, dev in _transient_deviations(leaders, runs, t)]


def transient_table(leaders, runs, t, t_late: float = 5.0):
    """Unnumbered Markdown table (an :class:`IPython.display.Markdown`) of the runs of :func:`transients`:
    initial speed, initial deviation from the periodic orbit, deviation at ``t_late``."""
    rows = ["| $\\gamma$ | $U_1(0)$ | initial deviation | deviation at $t=%g$ |" % t_late, "|---|---|---|---|"]
    rows += [f"| {g:g} | {u:.6f} | {number(a, 3)} | {number(b, 3)} |" for g, u, a, b in _transient_rows(leaders, runs, t, t_late)]
    return _markdown(rows)


def transient_gains_text(leaders, runs, t):
    r"""For each leader, by what factor the first-order start lowers the initial deviation and how many
    periods the decay :math:`e^{-3\gamma t/2}` would take for the same (MyST Markdown, an
    :class:`IPython.display.Markdown`, to be glued)."""
    rows = _transient_rows(leaders, runs, t, t[0])
    gains = []
    for (g, _, a_rest, _), (_, _, a_first, _) in zip(rows[::2], rows[1::2]):
        gains.append(f"at $\\gamma={g:g}$ the initial deviation drops by a factor {a_rest / a_first:.0f}, which the "
                     f"transient decay $e^{{-3\\gamma t/2}}$ would take {np.log(a_rest / a_first) / (1.5 * g):.1f} "
                     "periods to achieve")
    return _markdown(["; ".join(gains)])


def earlier_time_comparison(leaders, d_values, t, t2_first) -> Plot:
    r""":math:`t-d-t_2(t)` from each leader's exact inverse against the first-order expansion, one panel per
    leader (figure ``t_2_comparison``).

    Parameters
    ----------
    leaders : sequence of Leader
    d_values : sequence of float
        Separations, one colour each.
    t : array
        Times of one period.
    t2_first : callable
        ``t2_first(t, d, gamma)``, the expansion (black, dashed).
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(leaders), figsize=(11, 3.6), sharex=True)
    axes = np.atleast_1d(axes)
    cmap = plt.get_cmap("plasma")
    data = {"t": t}
    for ax, L in zip(axes, leaders):
        g = L.gamma
        for i, dd in enumerate(d_values):
            col = cmap(0.85 * i / max(1, len(d_values) - 1))
            num = t - dd - L.earlier_time(t, dd)
            asym = t - dd - t2_first(t, dd, g)
            ax.plot(t, num, "-", color=col, label=f"$d={dd:g}$")
            ax.plot(t, asym, "--", color="k", lw=0.9)
            data[f"num_gamma{g:g}_d{dd:g}"] = num
            data[f"asym_gamma{g:g}_d{dd:g}"] = asym
        ax.set_title(f"$\\gamma={g:g}$")
        ax.set_xlabel("$t$")
    axes[0].set_ylabel(r"$t-d-t_2(t)$")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(d_values), fontsize=10.5)
    return Plot(fig, data)


def earlier_time_table(leaders, d_values, t, t2_first, R, *, name: str, caption: str):
    r"""Numbered table: for each leader, its speed amplitude ``R(gamma)`` and the largest error of
    ``t2_first(t, d, gamma)`` against the exact :math:`t_2` over the separations ``d_values``."""
    rows = ["| $\\gamma$ | $R$ | error |", "|---|---|---|"]
    for L in leaders:
        err = max(np.max(np.abs(L.earlier_time(t, dd) - t2_first(t, dd, L.gamma))) for dd in d_values)
        rows.append(f"| {L.gamma:g} | {float(R(L.gamma)):.4f} | {number(err, 3)} |")
    return table(rows, name=name, caption=caption)
