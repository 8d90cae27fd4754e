"""Figures and tables of closed rings (the rings chapter): results of ``beyond.rings`` drawn for the book's column.

Each function takes what the chapter computed (ring states, Bloch spectra, ring/line comparisons,
separation-preserving ring flappings) and returns a :class:`~flapping_formations.plotting.style.Plot`
or a numbered table (:func:`flapping_formations.plotting.tables.table`).
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import PAGE_WIDTH_IN, Plot
from .tables import table

__all__ = ["symmetric_states", "stable_gaps_text", "bloch_check", "separation_comparison", "odd_alternating", "margin_table",
           "bloch_table", "stable_gaps_table", "odd_table"]


def symmetric_states(family, *, solo_speed: float, lattice_gap: float, show, n_ring: int) -> Plot:
    r"""Symmetric states of a passive ring against the gap, and their Bloch spectra (figure ``ring_symmetric_states``).

    Parameters
    ----------
    family : flapping_formations.beyond.rings.RingFamily
        The states found (``gap``, ``mean_speed``), their Bloch spectra at the wavenumbers ``q`` and
        their largest multipliers with the translation excluded (``worst``; < 1: stable for every ring size).
    solo_speed, lattice_gap : float
        The solo flyer's mean speed (the speed axis is relative to it) and the passive chain's lattice gap.
    show : sequence of float
        Gaps (keys of ``family.spectra``) whose multiplier curves are drawn.
    n_ring : int
        Ring size whose modes :math:`q=2\pi k/N` are marked.

    Returns
    -------
    Plot
        Left: mean speed against the gap, filled where stable; right: largest :math:`|\mu(q)|`.
    """
    import matplotlib.pyplot as plt

    from .style import COLORS

    if not family.states:
        raise ValueError("family must hold at least one ring state; got none")
    missing = [g for g in show if g not in family.spectra]
    if missing:
        raise ValueError(f"show must name gaps of family.spectra; {missing} are not among {sorted(family.spectra)}")
    states, curves, q, worst = family.states, family.spectra, family.q, family.worst
    d_f = np.array([st.gap for st in states])
    U_f = np.array([st.mean_speed for st in states])
    stable = np.asarray(worst) < 1
    blue, red = COLORS["in"], COLORS["out"]
    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.98, 4.2))
    ax = axes[0]
    ax.axhline(1, color="0.6", lw=0.8)
    ax.axvline(lattice_gap, color="0.4", ls=":", lw=1.2, label=f"passive chain's lattice gap {lattice_gap:.4f}")
    ax.plot(d_f[~stable], U_f[~stable] / solo_speed, "o", mfc="w", color=red, ms=6, label="unstable")
    ax.plot(d_f[stable], U_f[stable] / solo_speed, "o", color=blue, ms=6, label="stable for every $N$")
    ax.set_xlabel("mean gap $d=C/N$")
    ax.set_ylabel(r"ring speed $\bar U\,/\,\bar U_{\rm solo}$")
    ax.legend(fontsize=10)
    ax = axes[1]
    cols = plt.get_cmap("viridis")(np.linspace(0.05, 0.85, len(show)))
    data = {"d": d_f, "U_over_Usolo": U_f / solo_speed, "worst_multiplier": np.asarray(worst), "q": q}
    kq = 2 * np.pi * np.arange(n_ring // 2 + 1) / n_ring
    for g, col in zip(show, cols):
        ax.plot(q, curves[g][:, 0], "-", color=col, lw=2, label=f"$d={g:.3g}$")
        ax.plot(kq, np.interp(kq, q, curves[g][:, 0]), "o", color=col, ms=5)
        data[f"mu_max_d{g:.4g}"] = curves[g][:, 0]
    ax.axhline(1, color="0.6", lw=0.8)
    ax.set_xlabel("Bloch wavenumber $q$ (rad per flyer)")
    ax.set_ylabel(r"largest $|\mu|$")
    ax.set_xlim(0, np.pi)
    ax.legend(fontsize=10)
    return Plot(fig, data)


def stable_gaps_text(family) -> str:
    """One sentence (MyST Markdown): the sampled gaps, or ranges of them, where a family's symmetric state is stable."""
    if not np.any(family.stable):
        return "No sampled gap gives a stable symmetric state"
    win = ", ".join(f"${a:.3g}$" if a == b else f"${a:.3g}\\le d\\le{b:.3g}$" for a, b in family.stable_intervals())
    return f"Stable symmetric states exist at the sampled gaps {win}"


def bloch_check(runs) -> Plot:
    r"""Growth of an excited Bloch mode in nonlinear ring runs against its multiplier (figure ``ring_bloch_check``).

    Parameters
    ----------
    runs : sequence of flapping_formations.beyond.rings.BlochRun
        Nonlinear runs, each with its gap, mode, amplitude :math:`A_k(t)` at half-integer times and
        leading :math:`|\mu|`.

    Returns
    -------
    Plot
        Markers: :math:`A_k/A_k(t_0)`; lines: :math:`|\mu|^t` drawn through the last sample.
    """
    import matplotlib.pyplot as plt

    if not runs:
        raise ValueError("runs must hold at least one BlochRun; got none")
    fig, ax = plt.subplots(figsize=(8.5, 4.6))
    data = {}
    for r, col in zip(runs, plt.get_cmap("tab10")(np.arange(len(runs)))):
        g, k, t_s, A, mu = r.gap, r.k, r.t, r.amplitude, r.multiplier
        ax.semilogy(t_s, A / A[0], "o", color=col, ms=6, label=f"$d={g:g}$, $k={k}$: nonlinear")
        ax.semilogy(t_s, (A[-1] / A[0]) * mu ** (t_s - t_s[-1]), "-", color=col, lw=1.2,
                    label=f"$|\\mu|^t$, $|\\mu|={mu:.4f}$")
        data[f"t_d{g:g}_k{k}"], data[f"A_d{g:g}_k{k}"] = t_s, A / A[0]
    ax.set_xlabel("$t$ (periods)")
    ax.set_ylabel(r"$A_k(t)\,/\,A_k(1/2)$")
    ax.legend(fontsize=9, ncol=2)
    return Plot(fig, data)


def separation_comparison(gaps, comparisons: dict) -> Plot:
    r"""Separation-preserving rings against open lines of the same size and gap (figure ``ring_separation``).

    Parameters
    ----------
    gaps : sequence of float
        The gaps compared.
    comparisons : dict of str -> sequence of flapping_formations.beyond.rings.RingLineComparison
        By sign pattern (``'in-phase'``, ``'out-of-phase'``), one comparison per gap.

    Returns
    -------
    Plot
        Left: mean :math:`\|V_n\|_2` (grey: the solo flyer's); right: largest :math:`|\mu|`.
    """
    import matplotlib.pyplot as plt

    from .style import COLORS

    fig, axes = plt.subplots(1, 2, figsize=(PAGE_WIDTH_IN * 0.98, 4.2))
    data = {"d": np.array(gaps)}
    for s, c in comparisons.items():
        if len(c) != len(gaps):
            raise ValueError(f"comparisons[{s!r}] must have one entry per gap ({len(gaps)}); got {len(c)}")
        col = COLORS["in"] if s == "in-phase" else COLORS["out"]
        axes[0].plot(gaps, [x.ring_cost for x in c], "o-", color=col, label=f"ring, {s}")
        axes[0].plot(gaps, [x.line_cost for x in c], "s--", color=col, mfc="w", label=f"line, {s}")
        axes[1].semilogy(gaps, [x.ring_max_abs for x in c], "o-", color=col, label=f"ring, {s}")
        axes[1].semilogy(gaps, [x.line_max_abs for x in c], "s--", color=col, mfc="w", label=f"line, {s}")
        data[f"ring_cost_{s}"] = [x.ring_cost for x in c]
        data[f"line_cost_{s}"] = [x.line_cost for x in c]
        data[f"ring_mu_{s}"] = [x.ring_max_abs for x in c]
        data[f"line_mu_{s}"] = [x.line_max_abs for x in c]
    axes[0].axhline(1 / np.sqrt(2), color="0.6", lw=0.8)
    axes[0].set_ylabel(r"mean $\|V_n\|_2$ over the flyers")
    axes[1].axhline(1, color="0.6", lw=0.8)
    axes[1].set_ylabel(r"largest $|\mu|$ (translation excluded)")
    for ax in axes:
        ax.set_xlabel("gap $d$")
        ax.legend(fontsize=9)
    return Plot(fig, data)


def odd_alternating(odd, even) -> Plot:
    r"""Each flyer's flapping amplitude in odd alternating rings (figure ``ring_odd_alternating``).

    Parameters
    ----------
    odd : sequence of flapping_formations.beyond.rings.RingSeparationFlapping
        Alternating separation-preserving flapping of rings of odd size (flyers N and 1 in phase).
    even : flapping_formations.beyond.rings.RingSeparationFlapping
        An even ring at the same gap: its uniform amplitude is the dashed line.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4.4))
    ax.axhline(even.rms()[0], color="0.3", ls="--", lw=1.2, label="even $N$ (every flyer)")
    data = {}
    for sep, col in zip(odd, plt.get_cmap("viridis")(np.linspace(0.1, 0.8, len(odd)))):
        rms = sep.rms()
        N = rms.size
        ax.plot(np.arange(1, N + 1), rms, "o-", color=col, label=f"$N={N}$")
        data[f"rms_N{N}"] = rms
    ax.set_xlabel("flyer $n$ (flyers $N$ and 1 are the in-phase pair)")
    ax.xaxis.set_major_locator(plt.MaxNLocator(integer=True))
    ax.set_ylabel(r"$\|V_n\|_2$")
    ax.legend(fontsize=10)
    return Plot(fig, data)


def margin_table(margins, *, name: str, caption: str):
    """Worst mode, largest multiplier and margin of rings of increasing size (``rings.ring_margins``)."""
    rows = ["| ring size $N$ | worst mode $k$ | largest $\\lvert\\mu\\rvert$ | margin $1-\\max\\lvert\\mu\\rvert$ | "
            "margin $\\times N^2$ |", "|---|---|---|---|---|"]
    rows += [f"| {N} | {k} | {w:.8f} | {number(m, 3)} | {m * N ** 2:.3f} |"
             for N, k, w, m in zip(margins.sizes, margins.worst_mode, margins.worst, margins.margin)]
    return table(rows, name=name, caption=caption)


def bloch_table(runs, *, name: str, caption: str, speeds: bool = False, signs=None):
    """Leading multiplier of a Bloch mode against the nonlinear growth over the last period, one row per run.

    ``runs`` are :class:`~flapping_formations.beyond.rings.BlochRun` results; ``speeds`` adds the column
    of the ring's mean speed, ``signs`` (one per run) the sign pattern column.
    """
    head = "| gap $d$ |" + (" ring speed $\\bar U$ |" if speeds else "") + (" signs |" if signs is not None else "")
    rows = [head + " mode $k$ | leading $\\lvert\\mu\\rvert$ | nonlinear growth, last period | difference |"]
    rows.append("|---" * (4 + 1 + bool(speeds) + (signs is not None)) + "|")
    for i, r in enumerate(runs):
        mid = (f" {r.mean_speed:.5f} |" if speeds else "") + (f" {signs[i]} |" if signs is not None else "")
        rows.append(f"| {r.gap:g} |{mid} {r.k} | {r.multiplier:.6f} | {r.growth:.6f} | {100 * r.difference:+.3f} % |")
    return table(rows, name=name, caption=caption)


def stable_gaps_table(gaps, comparisons: dict, *, name: str, caption: str):
    """Per sign pattern: gaps where the ring, the line is stable, and where the ring is cheaper."""
    rows = ["| signs | gaps where the ring is stable | gaps where the line is stable | ring cheaper than the line at |",
            "|---|---|---|---|"]

    def listed(keep):
        return ", ".join(f"{g:g}" for g, k in zip(gaps, keep) if k) or "none"
    for s, c in comparisons.items():
        rows.append(f"| {s} | {listed([x.ring_stable for x in c])} | {listed([x.line_stable for x in c])} | "
                    f"{listed([x.ring_cost < x.line_cost for x in c])} |")
    return table(rows, name=name, caption=caption)


def odd_table(odd, odd_stability, even, even_stability, *, name: str, caption: str):
    """Sign pattern, flapping amplitudes, mean cost and largest multiplier of odd alternating rings and an even one."""
    rows = ["| $N$ | pattern | $\\|V_n\\|_2$ from flyer 1 on | mean cost | largest $\\lvert\\mu\\rvert$ |",
            "|---|---|---|---|---|"]
    for sep, st in zip(odd, odd_stability):
        rms = sep.rms()
        pat = "".join("+" if v > 0 else "−" for v in sep.signs)
        rows.append(f"| {rms.size} | {pat} | {', '.join(f'{v:.3f}' for v in rms)} | {rms.mean():.4f} | {st.max_abs[0]:.3f} |")
    rms = even.rms()
    rows.append(f"| {rms.size} | alternating | all {rms[0]:.3f} | {rms.mean():.4f} | {even_stability.max_abs.max():.3f} |")
    return table(rows, name=name, caption=caption)
