"""Figures and checked claims of the feedback chapter: each figure function takes result objects of
:mod:`flapping_formations.beyond.feedback` and returns a :class:`~flapping_formations.plotting.style.Plot`;
each ``*_claims`` function records a section's claims, their evidence in rendered maths, in a
:class:`~flapping_formations.plotting.claims.Claims`."""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import PAGE_WIDTH_IN, Plot

__all__ = ["stability_map", "peaks_along_chain", "surge_peaks", "cohesive_size", "laws_text", "map_claims",
           "ring_claims", "surge_claims", "cohesive_claims"]


def stability_map(smap) -> Plot:
    r""":math:`\rho_{\max}` over :math:`(k_p,k_d)`, one panel per sensing delay; the string-stable
    region (:math:`\rho_{\max}<1`) hatched and outlined.  ``smap`` is a ``StabilityMap``."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    nt = smap.tau_s.size
    fig, axes = plt.subplots(1, nt, figsize=(PAGE_WIDTH_IN * 0.98, 3.6), sharey=True, squeeze=False,
                             layout="constrained")
    norm = LogNorm(vmin=0.9, vmax=max(4.0, float(np.max(smap.rho_max))))
    data = {"k_p": smap.k_p, "k_d": smap.k_d}
    for a, ax in enumerate(axes[0]):
        R = smap.rho_max[a]
        im = ax.pcolormesh(smap.k_p, smap.k_d, R, norm=norm, cmap="magma_r", shading="nearest")
        xe, ye = _edges(smap.k_p), _edges(smap.k_d)
        for b, c in zip(*np.nonzero(R < 1.0)):          # string-stable cells: hatched, outlined
            ax.add_patch(Rectangle((xe[c], ye[b]), xe[c + 1] - xe[c], ye[b + 1] - ye[b], fill=False, hatch="//",
                                   edgecolor="c", lw=1.2))
        ax.set_title(f"$\\tau_s={smap.tau_s[a]:g}$ periods", fontsize=11)
        ax.set_xlabel("$k_p$")
        data[f"rho_max_tau{a}"] = R.ravel()
    axes[0, 0].set_ylabel("$k_d$")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.9).set_label(r"$\rho_{\max}$ (growth per flyer)")
    return Plot(fig, data)


def _edges(v):
    """Cell edges around the grid values ``v`` (midpoints, the ends mirrored)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def peaks_along_chain(runs, labels, predictions=None, *, y_min=None) -> Plot:
    r"""Peak gap deviation (per unit initial disturbance) against flyer index, one colour per law,
    with the linear predictions (dashed, same colour) where given.

    ``runs`` holds one ``FeedbackRun`` per law, or per law a list of runs of chains of increasing
    length: the longest is drawn as a line, the shorter ones as open markers on it (a chain is
    causal, so a shorter chain is the longer one's first flyers).  ``predictions[k]``, if given,
    has one value per flyer of law k's longest chain (NaN where no prediction is drawn).  With
    chains over 100 flyers the flyer axis is logarithmic; ``y_min``, if given, is the lower end of
    the peak axis (the flyers the wave has not reached lie far below it)."""
    import matplotlib.pyplot as plt

    from .style import COLORS

    if len(runs) != len(labels):
        raise ValueError(f"labels must name every run: {len(runs)} runs, {len(labels)} labels")
    groups = [list(g) if isinstance(g, (list, tuple)) else [g] for g in runs]
    colors = [COLORS["out"], COLORS["in"], "0.35", "#7a4bd0"]
    markers = ["s", "^", "D", "v"]
    longest = max(g[-1].peak.size + 1 for g in groups)
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.8, 4.2))
    data = {}
    for k, (g, lab) in enumerate(zip(groups, labels)):
        c = colors[k % len(colors)]
        for q, r in enumerate(g):
            n = np.arange(2, r.peak.size + 2)
            y = r.peak / abs(r.epsilon)
            data[f"n_{k}_{q}"], data[f"peak_{k}_{q}"] = n, y
            if q == len(g) - 1:
                ax.plot(n, y, "-", lw=1.4, color=c, label=f"{lab}, chain of {n[-1]}")
            else:
                ax.plot(n, y, markers[q % len(markers)], ms=5, mfc="none", mew=1.1, color=c,
                        label=f"{lab}, chain of {n[-1]}")
        if predictions is not None and predictions[k] is not None:
            n = np.arange(2, g[-1].peak.size + 2)
            ax.plot(n, predictions[k], "--", lw=1.6, color=c, label=f"{lab}: linear theory")
            data[f"linear_{k}"] = np.asarray(predictions[k], dtype=float)
    ax.set_yscale("log")
    if y_min is not None:
        ax.set_ylim(bottom=float(y_min))
    if longest > 100:
        ax.set_xscale("log")
    ax.set_xlabel("flyer $n$")
    ax.set_ylabel(r"peak $|d_n-d_n^{\rm ref}|\,/\,\epsilon$")
    ax.legend(fontsize=9, ncol=2 if sum(len(g) for g in groups) > 4 else 1)
    return Plot(fig, data)


def surge_peaks(study, *, y_min=1e-3) -> Plot:
    r"""Peak gap deviation along chains after the leader's surge, passive and controlled, with the linear
    predictions (dashed): :func:`peaks_along_chain` of a ``SurgeChains``
    (:func:`~flapping_formations.beyond.feedback.surge_chains`)."""
    return peaks_along_chain([list(study.passive), list(study.controlled)], ["passive", f"$k_d={study.law.k_d:g}$"],
                             [study.linear_passive, study.linear_controlled], y_min=y_min)


def cohesive_size(cs, rho_max=None, *, passive=None) -> Plot:
    r"""Flyers that stay in formation against the rate gain, one curve per sensing delay, with the
    interval of the mean over the members as error bars (``CohesiveSize``).  ``rho_max``, if given
    (shape ``(n_tau, n_d)``, the linear transfer's growth per flyer of each cell), fills the markers
    of the string-stable cells (:math:`\rho_{\max}<1`) and leaves the others open.  ``passive``, if
    given (a ``CohesiveSize`` of the passive law), is drawn as a dotted line at its mean size."""
    import matplotlib.pyplot as plt

    from .style import COLORS

    colors = [COLORS["in"], "#7a4bd0", COLORS["out"], "0.35"]
    markers = ["o", "s", "^", "D"]
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH_IN * 0.8, 4.6), layout="constrained")
    data = {"k_d": np.asarray(cs.k_d, dtype=float)}
    n_tau = cs.tau_s.size
    span = float(np.ptp(cs.k_d)) or 1.0
    for a in range(n_tau):
        c, m = colors[a % len(colors)], markers[a % len(markers)]
        x = cs.k_d + (a - (n_tau - 1) / 2) * 0.012 * span          # side by side, so the bars stay apart
        y = cs.mean[a]
        err = np.array([y - cs.low[a], cs.high[a] - y])
        ax.errorbar(x, y, yerr=err, fmt="-", color=c, lw=1.3, capsize=4, label=f"$\\tau_s={cs.tau_s[a]:g}$ periods")
        if rho_max is None:
            ax.plot(x, y, m, color=c, ms=7)
        else:
            st = np.asarray(rho_max[a]) < 1.0
            ax.plot(x[st], y[st], m, color=c, ms=7)
            ax.plot(x[~st], y[~st], m, color=c, ms=7, mfc="white", mew=1.4)
            data[f"rho_max_tau{a}"] = np.asarray(rho_max[a], dtype=float)
        data[f"mean_tau{a}"], data[f"low_tau{a}"], data[f"high_tau{a}"] = y, cs.low[a], cs.high[a]
    ax.axhline(cs.n_flyers, color="0.5", ls="--", lw=1.0)
    if passive is not None:
        pm = float(np.mean(passive.mean))
        ax.axhline(pm, color="k", ls=":", lw=1.4)
        ax.text(float(cs.k_d[0]) + 0.83 * span, pm / 1.08, f"passive chain ({pm:.0f})", fontsize=9.5, ha="center",
                va="top")
        data["passive_mean"] = np.array([pm])
    ax.text(float(cs.k_d[0]), cs.n_flyers * 1.08, f"whole chain ({cs.n_flyers} flyers)", fontsize=9.5, color="0.3")
    ax.set_yscale("log")
    ax.set_ylim(1.5, cs.n_flyers * 1.6)
    ticks = [v for v in (2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000) if v <= cs.n_flyers * 1.6]
    ax.set_yticks(ticks, [str(v) for v in ticks])
    ax.minorticks_off()
    ax.set_xlabel(f"rate gain $k_d$ (with $k_p={cs.k_p:g}$)")
    ax.set_ylabel(f"flyers in formation after {cs.t_end:g} periods")
    note = "filled: string stable, $\\rho_{\\max}<1$; open: $\\rho_{\\max}>1$" if rho_max is not None else None
    ax.legend(fontsize=9.5, loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=n_tau, title=note,
              title_fontsize=9.5, frameon=False)            # above the axes: the curves fill the panel
    return Plot(fig, data)


def laws_text(verdict, cells) -> str:
    r"""The laws of ``cells`` of a ``CohesiveVerdict`` with their :math:`\rho_{\max}`, as MyST Markdown
    (``"none"`` for no cell)."""
    cs = verdict.sizes
    return ", ".join(f"$k_d={cs.k_d[b]:g}$ at $\\tau_s={cs.tau_s[a]:g}$ ($\\rho_{{\\max}}={verdict.rho_max[a, b]:.2f}$)"
                     for a, b in cells) or "none"


def map_claims(claims, smap, controlled, passive_rho) -> None:
    r"""Record the stability map's claims: at zero gain the feedback transfer is the passive one (its
    :math:`\rho_{\max}` against the largest ``passive_rho`` of the passive chains' own transfer at the
    same frequencies), the ``controlled`` law (a ``FeedbackTransfer``) is string stable, and the longest
    sensing delay of ``smap`` (a ``StabilityMap``) leaves a string-stable fraction no larger than none."""
    frac = 100 * np.asarray(smap.stable, dtype=float).mean(axis=(1, 2))
    claims.close("With every gain zero the feedback transfer equals the passive transfer", smap.passive_rho_max,
                 float(np.max(passive_rho)), atol=2e-3,
                 evidence="$\\rho_{\\max}$ of the map at $k=0$ against the largest $\\rho$ of `passive.wave_transfer` "
                          "at the same frequencies")
    claims.holds("Rate feedback without delay makes the chain string stable (linear)", controlled.string_stable,
                 f"$1-\\rho_{{\\max}}=$ {number(1 - controlled.rho_max)} $>0$, the maximum at $\\omega=$ "
                 f"{number(controlled.rho_max_frequency)} ($\\rho\\to1$ as $\\omega\\to0$; harmonic balance)")
    claims.holds("A sensing delay shrinks the string-stable region", frac[-1] <= frac[0],
                 f"stable fraction {frac[0]:.0f} % at $\\tau_s=0$, {frac[-1]:.0f} % at "
                 f"$\\tau_s={float(smap.tau_s[-1]):g}$")


def ring_claims(claims, closure, k_d: float) -> None:
    r"""Record the ring's claims from a ``RingClosure``: at zero gain the closed chain's Bloch multipliers
    are the passive ring's (to :math:`2\times10^{-5}`), and under rate gain ``k_d`` its neutral mode is a
    wave the open chain passes on unchanged (an eigenvalue :math:`e^{iq_c}` to :math:`10^{-9}`)."""
    neutral = closure.neutral
    claims.close("Closed periodically, the chain's transfer at zero gain gives the passive ring's Bloch multipliers",
                 closure.difference, 0.0, atol=2e-5,
                 evidence="harmonic balance on the chain's lattice orbit against `rings.bloch_spectrum` (RK4 at 240 "
                          f"steps): largest difference of $|\\mu|$ over {np.size(closure.q)} wavenumbers")
    claims.close("Under feedback, the ring's neutral Bloch mode is a wave the open chain passes on unchanged",
                 neutral.mismatch, 0.0, atol=1e-9,
                 evidence=f"$|\\lambda-e^{{iq_c}}|$ of the chain's map at $\\omega_c$ ($k_d={k_d:g}$, "
                          f"$q_c={neutral.q:.4f}$)")


def surge_claims(claims, chains, passive_rho_max: float) -> None:
    r"""Record the claims of the leader's surge from a ``SurgeChains``: the passive chain amplifies (its
    ``passive_rho_max`` above 1 and the nonlinear peak growing from flyer 2 to flyer 6), the controlled
    chains stay whole with falling peaks, their peak decays like :math:`n^{-1/2}` (fitted exponent within
    0.15), and the chains are causal (a shorter chain is a longer one's first flyers, in its deviations
    to :math:`10^{-12}` and in the flyers a passive chain keeps)."""
    pk, pp, reach, breaks, sizes = chains.controlled_peak, chains.passive_peak, chains.reach, chains.breaks, chains.sizes
    claims.holds("The passive chain amplifies gap waves ($\\rho_{\\max}>1$), as in the passive-chains chapter",
                 passive_rho_max > 1 and pp[4] > pp[0],
                 f"exact transfer {passive_rho_max:.4f}; nonlinear peak over $\\epsilon$ {pp[0]:.3g} at flyer 2, "
                 f"{pp[4]:.3g} at flyer 6; {breaks[-1]} of {sizes[-1]} intact")
    claims.holds("and the nonlinear chains confirm it: every flyer intact, peaks falling along the chain",
                 chains.controlled_whole and pk[reach - 2] < pk[0],
                 f"{chains.controlled[-1].n_intact} of {sizes[-1]} intact; peak over $\\epsilon$ {pk[0]:.3f} at "
                 f"flyer 2, {pk[reach - 2]:.3f} at flyer {reach}")
    claims.close("The peak under rate feedback decays like the diffusive $n^{-1/2}$ of the linear transfer",
                 chains.slope, -0.5, atol=0.15,
                 evidence=f"log-log fit over flyers {chains.fit_from}–{reach} of the nonlinear chain")
    claims.holds("Chains are causal: a shorter chain is the longer one's first flyers, to round-off",
                 chains.causal_difference <= 1e-12,
                 f"largest difference {number(chains.causal_difference, 2)} between chains of "
                 f"{', '.join(map(str, sizes))} flyers run as separate rows")
    claims.holds("A passive chain keeps the same flyers whatever its length beyond them (causality)",
                 list(breaks) == [min(N, breaks[-1]) for N in sizes],
                 f"flyers intact {', '.join(map(str, breaks))} in chains of {', '.join(map(str, sizes))}")


def cohesive_claims(claims, verdict, passive, direct, rerun, widest) -> None:
    r"""Record the claims of the noisy chains from a ``CohesiveVerdict``: the ``passive`` grid (no gains,
    a ``CohesiveSize``) keeps the flyers of the ``direct`` noiseless run (a ``FeedbackRun``), every
    string-stable cell keeps every flyer, among the string-unstable cells the sizes fall as
    :math:`\rho_{\max}` rises (negative rank correlation), and ``rerun`` (the cell ``widest`` computed
    again, a one-cell ``CohesiveSize``) gives every chain's size again."""
    coh = verdict.sizes
    claims.holds("Without gains a noisy chain is the noiseless passive chain (no sensor is read)",
                 bool(np.all(passive.n_intact == direct.n_intact)),
                 f"{', '.join(map(str, np.ravel(passive.n_intact)))} flyers kept in the noisy ensemble; "
                 f"{direct.n_intact} in a direct noiseless run")
    claims.holds("Every cell the linear transfer calls string stable keeps every flyer of every noisy chain",
                 verdict.stable_keep_whole, f"{len(verdict.stable)} cells with $\\rho_{{\\max}}<1$, sizes " + "; ".join(
                     f"$k_d={coh.k_d[b]:g}$, $\\tau_s={coh.tau_s[a]:g}$: {coh.mean[a, b]:.0f}" for a, b in verdict.stable))
    claims.holds("Among the string-unstable cells, the more a law amplifies per flyer, the fewer flyers it keeps",
                 verdict.rank < 0, f"Spearman rank correlation of $\\rho_{{\\max}}$ and mean size {verdict.rank:.2f} "
                 f"over {len(verdict.unstable)} cells ($\\rho_{{\\max}}$, mean size: "
                 + "; ".join(f"{verdict.rho_max[c]:.3f}, {coh.mean[c]:.1f}" for c in verdict.unstable) + ")")
    claims.holds("A seeded re-run of the cell with the widest interval gives every chain's size again",
                 np.array_equal(rerun.n_intact[0, 0], coh.n_intact[widest]),
                 f"sizes {', '.join(map(str, rerun.n_intact[0, 0]))} against "
                 f"{', '.join(map(str, coh.n_intact[widest]))}")
