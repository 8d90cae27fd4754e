"""Numbers, sentences and claim families of the passive-chains chapter, read off its result objects.

Each function takes what :mod:`flapping_formations.beyond.passive` returned to the chapter -- a
branch survey, chain runs, a separation scan, ensembles of unequal flyers -- and gives the named
values that the chapter glues into its prose (numbers, or sentences of MyST Markdown as
:class:`IPython.display.Markdown`), or records a family of checked claims on a
:class:`~flapping_formations.plotting.claims.Claims`.  The chapter's figures and tables are drawn
by :mod:`flapping_formations.plotting.plots`.
"""

from __future__ import annotations

import numpy as np

from . import plots

__all__ = ["wave_numbers", "branch_numbers", "hit_text", "collision_numbers", "separation_numbers",
           "heterogeneous_numbers", "theory_claims", "separation_claims", "heterogeneous_claims"]


def _markdown(text: str):
    from IPython.display import Markdown
    return Markdown(text)


def _branch(survey, branch: int) -> int:
    n = len(survey.runs)
    if not (isinstance(branch, (int, np.integer)) and -n <= branch < n):
        raise ValueError(f"branch must be an index into the survey's {n} lattices; got {branch!r}")
    return int(branch)


def wave_numbers(survey, branch: int = 0, *, tolerance: float = 0.1) -> dict:
    r"""The wave on one lattice branch of a :class:`~flapping_formations.beyond.passive.BranchSurvey`, as named values.

    Returns
    -------
    dict
        ``g_nl``: measured growth per flyer of the peak over the survey's window (smallest
        :math:`\epsilon`); ``g_ex``, ``g_av``: the exact transfer's and the averaged theory's peak gain
        with the :math:`n^{-1/2}` spreading; ``g_inv``: the averaged theory's full inverse transform;
        ``e_ex``, ``e_av``, ``e_inv``: their differences from ``g_nl`` in per cent; ``rho1``,
        ``rho1_w``: :math:`\rho_{\max}` and its frequency; ``gav1``: the averaged theory's peak gain;
        ``a``, ``b``: the window's flyers; ``eps0``: the smallest widening; ``ppf0``: periods the peak
        takes per flyer; ``carrier``: the period :math:`2\pi/\omega` of the most amplified wave;
        ``dep``: where each larger widening leaves the linear run by more than ``tolerance``
        (:func:`~flapping_formations.plotting.plots.departure_text`).
    """
    k = _branch(survey, branch)
    g_nl, g_ex = float(survey.growth()[k]), float(survey.predicted()[k])
    g_av, g_inv = float(survey.predicted(averaged=True)[k]), float(survey.linear_growth()[k])
    wt = survey.transfers[k]
    a, b = survey.window
    return {"g_nl": g_nl, "g_ex": g_ex, "g_av": g_av, "g_inv": g_inv, "rho1": float(wt.rho_max),
            "rho1_w": float(wt.rho_max_frequency), "gav1": float(wt.peak_gain_averaged),
            "e_ex": 100 * (g_ex / g_nl - 1), "e_av": 100 * (g_av / g_nl - 1), "e_inv": 100 * (g_inv / g_nl - 1),
            "a": int(a), "b": int(b), "eps0": survey.epsilons[0], "ppf0": float(survey.periods_per_flyer()[k]),
            "carrier": float(2 * np.pi / wt.rho_max_frequency), "dep": plots.departure_text(survey, k, tolerance)}


def branch_numbers(survey) -> dict:
    r"""Every branch of a survey side by side: growth, prediction, longest chain (``k``: branch index).

    Returns
    -------
    dict
        ``gr{k}``: measured growth per flyer; ``pr{k}``: the exact transfer with the :math:`n^{-1/2}`
        spreading; ``ex{k}``, ``inv{k}``: that prediction's and the averaged inverse transform's
        difference from the measured growth, in per cent; ``long{k}``: flyers still cohesive after the
        largest widening.
    """
    g, pred, inv, longest = survey.growth(), survey.predicted(), survey.linear_growth(), survey.longest()
    out = {}
    for k in range(len(survey.runs)):
        out.update({f"gr{k}": float(g[k]), f"pr{k}": float(pred[k]), f"long{k}": int(longest[k]),
                    f"ex{k}": float(100 * (pred[k] / g[k] - 1)), f"inv{k}": float(100 * (inv[k] / g[k] - 1))})
    return out


def hit_text(run):
    """Sentence (Markdown): how the cohesion test's run ended -- which flyer's gap closed or doubled, and when."""
    if run.event is None:
        return _markdown(f"the run ends at $t={float(run.t[-1]):.0f}$")
    t_hit, n_hit, kind = run.event
    return _markdown(f"flyer {int(n_hit)}'s gap {'closes' if kind.value == 'collision' else 'doubles'} at "
                     f"$t={float(t_hit):.2f}$")


def collision_numbers(runs, min_gaps) -> dict:
    """The cohesion test at a coarse and a fine step (``runs``: two chain runs, ``min_gaps``: each flyer's smallest gap).

    Returns
    -------
    dict
        ``who``: the flyer the coarse run loses; ``who_min``: that flyer's smallest gap in the fine
        run; ``intact_c``, ``intact_f``: intact flyers of the coarse and the fine run.
    """
    if len(runs) != 2 or len(min_gaps) != 2:
        raise ValueError(f"runs and min_gaps must hold a coarse and a fine run; got {len(runs)} and {len(min_gaps)}")
    coarse, fine = runs
    who = coarse.n_intact + 1
    if not 2 <= who <= len(min_gaps[1]) + 1:
        raise ValueError(f"the coarse run loses no flyer of the fine run's {len(min_gaps[1]) + 1}: "
                         f"{coarse.n_intact} intact")
    return {"who": int(who), "who_min": float(min_gaps[1][who - 2]), "intact_c": int(coarse.n_intact),
            "intact_f": int(fine.n_intact)}


def separation_numbers(scan, cases, measured, runs) -> dict:
    r"""Where separation-preserving chains amplify, and what their nonlinear runs did.

    ``scan`` is a :class:`~flapping_formations.beyond.passive.SeparationScan`; ``cases``, ``measured``
    and ``runs`` as for :func:`~flapping_formations.plotting.plots.separation_run_summary`.

    Returns
    -------
    dict
        ``sep_stable``: (sign, gap) pairs with stable blocks; ``sep_amp``, ``sep_dec``: those that
        amplify a gap wave and those that do not; ``sep_where``, ``sep_runs``: the two sentences.
    """
    return {"sep_amp": int(scan.amplifies.sum()), "sep_dec": int(scan.decays.sum()),
            "sep_stable": int((scan.block < 1).sum()), "sep_where": plots.separation_regions(scan),
            "sep_runs": plots.separation_run_summary(cases, measured, runs)}


def heterogeneous_numbers(results: dict) -> dict:
    r"""Summary and verdict of the unequal-flyer ensembles (``results``: kind -> HeterogeneousGrowth).

    An ensemble lowers the growth when its first spread is :math:`\sigma=0` and the 95 % interval at
    its largest spread lies wholly below that equal chain's growth.

    Returns
    -------
    dict
        ``het``: the means with their intervals (:func:`~flapping_formations.plotting.plots.heterogeneous_summary`);
        ``het_verdict``: whether unequal flyers lower the growth
        (:func:`~flapping_formations.plotting.plots.heterogeneous_verdict`).
    """
    lower = {k: bool(h.sigma[0] == 0 and h.interval.high[-1] < h.growth[0, 0]) for k, h in results.items()}
    return {"het": plots.heterogeneous_summary(results), "het_verdict": plots.heterogeneous_verdict(lower)}


def theory_claims(claims, survey, names) -> None:
    r"""Record, per branch, the form of the linear theory the chapter says applies there, and that the others miss.

    Where the wave grows (a narrow-band packet) the exact growth with the :math:`n^{-1/2}` spreading
    must predict the measured growth to 1 %; on every branch but the tightest (coefficients whose
    oscillation within a period does not matter) so must the averaged theory's inverse transform.
    One more claim: the forms said not to apply -- the averaged inverse transform on the tightest
    branch, the :math:`n^{-1/2}` law where the wave decays -- miss by more than 1 %.
    """
    if len(names) != len(survey.runs):
        raise ValueError(f"names must name every branch: {len(survey.runs)} branches, {len(names)} names")
    g_m, g_x, g_i = survey.growth(), survey.predicted(), survey.linear_growth()
    a, b = survey.window
    for k, nm in enumerate(names):
        if g_m[k] > 1:
            claims.close(f"{nm}: the exact linear growth with the $n^{{-1/2}}$ spreading predicts the measured growth "
                         f"between flyers {a} and {b} to 1 %", g_x[k], g_m[k], rtol=0.01)
        if k > 0:
            claims.close(f"{nm}: the averaged theory's inverse transform predicts it to 1 %", g_i[k], g_m[k], rtol=0.01)
    miss = [abs(g_i[0] / g_m[0] - 1)] + [abs(g_x[k] / g_m[k] - 1) for k in range(len(names)) if g_m[k] <= 1]
    claims.holds("Where the text says a form of the theory does not apply, it misses by more than 1 %: the averaged "
                 "inverse transform on L1, the $n^{-1/2}$ law on a branch where the wave decays",
                 all(m > 0.01 for m in miss), "misses " + ", ".join(f"{100 * m:.1f} %" for m in miss))


def separation_claims(claims, scan, measured) -> None:
    r"""Record the separation-preserving chains' claims: with stable blocks they amplify at some gaps and
    damp at others (over ``scan``, a :class:`~flapping_formations.beyond.passive.SeparationScan`), and each
    nonlinear run of ``measured`` (``(d, sign, growth per flyer)``) grows exactly where the linear
    :math:`\rho_{\max}` of the scan at its (sign, gap) exceeds 1 (NaN, not sampled or no stable block,
    counts as not exceeding it)."""
    rho_at = {(s, float(d)): scan.rho[i, j] for i, s in enumerate(scan.signs) for j, d in enumerate(scan.d)}
    stable_rho = scan.rho[scan.block < 1]
    claims.holds("Contrary to the paper's conclusions (arbitrarily long arrays insensitive to a perturbation of the "
                 "first gap), separation-preserving flapping with stable blocks amplifies the perturbation down the "
                 "chain at some gaps and damps it at others",
                 bool(stable_rho.size and np.nanmax(stable_rho) > 1 and np.nanmin(stable_rho) < 1),
                 f"growth per flyer {np.nanmin(stable_rho):.3f}–{np.nanmax(stable_rho):.3f} over the stable gaps scanned"
                 if stable_rho.size else "no stable gap scanned")
    linear = [rho_at.get((s, float(d)), np.nan) for d, s, _ in measured]
    claims.holds("Every nonlinear separation-preserving run grows where the linear $\\rho_{\\max}>1$ and decays where "
                 "it is $\\le1$", all((g > 1) == (r > 1) for (_, _, g), r in zip(measured, linear)),
                 "; ".join(f"{s} $d={d:g}$: {g:.3f} (linear {r:.3f})" for (d, s, g), r in zip(measured, linear)))


def heterogeneous_claims(claims, results: dict) -> None:
    r"""Record the unequal-flyer claims (``results``: kind ``"gamma"`` or ``"amplitude"`` -> HeterogeneousGrowth
    whose first spread is :math:`\sigma=0`): per kind, the 95 % interval at the largest spread reaches the
    equal chain's growth (no significant lowering), and at every spread but the first the whole interval
    lies above 1 (the wave still amplifies)."""
    what = {"gamma": "masses", "amplitude": "amplitudes"}
    for kind, hg in results.items():
        g0, iv = hg.growth[0, 0], hg.interval
        claims.holds(f"Unequal {what[kind]} do not significantly lower the growth per flyer {{cite}}`newbolt2024flow`: "
                     f"the 95 % interval at $\\sigma={hg.sigma[-1]:g}$ reaches the equal chain's growth",
                     bool(hg.sigma[0] == 0 and iv.high[-1] >= g0),
                     f"equal {g0:.4f}; $\\sigma={hg.sigma[-1]:g}$: {iv.mean[-1]:.4f} [{iv.low[-1]:.4f}, {iv.high[-1]:.4f}]")
    low = {kind: float(np.nanmin(hg.interval.low[1:])) for kind, hg in results.items()}
    claims.holds("The wave still amplifies down chains of unequal flyers: at every spread tried the whole 95 % "
                 "interval of the growth per flyer lies above 1 (the suppression the experiments report is not "
                 "reproduced here)", all(v > 1 for v in low.values()),
                 "; ".join(f"{what[k]}: lowest lower bound {v:.4f}" for k, v in low.items()))
