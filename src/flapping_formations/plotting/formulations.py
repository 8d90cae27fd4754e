"""Figures and tables of the formulations chapter: the three formulations of ``simulate`` side by side.

Each function takes what :mod:`flapping_formations.solvers.simulation` returned to the chapter
(:class:`~flapping_formations.solvers.simulation.SimulationResult`,
:class:`~flapping_formations.solvers.simulation.FormulationComparison`,
:class:`~flapping_formations.solvers.simulation.ConvergenceStudy`) and returns a
:class:`~flapping_formations.plotting.style.Plot`, a numbered table
(:func:`flapping_formations.plotting.tables.table`) or a plain Markdown table.
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .style import COLORS, Plot
from .tables import table

__all__ = ["FORMS", "breaking_points_table", "closed_loop", "largest_gap_errors", "differences", "cross_check_table",
           "convergence", "work_table", "work_ratios"]

#: colour and marker of each formulation, in the order the chapter shows them
FORMS = {"iterative": (COLORS["in"], "o"), "delay": (COLORS["out"], "s"), "collocation": (COLORS["third"], "^")}
_FLOOR = 1e-17          # zeros drawn at this height on the log axes


def _check_forms(runs: dict, what: str):
    if not isinstance(runs, dict) or not runs:
        raise ValueError(f"{what} must be a non-empty dict; got {runs!r}")


def breaking_points_table(runs: dict, *, name: str, caption: str):
    """The breaking points of each follower found by each formulation (``runs``: formulation -> SimulationResult)."""
    _check_forms(runs, "runs")
    forms = list(runs)
    n_flyers = next(iter(runs.values())).n_flyers
    rows = ["| flyer | " + " | ".join(f"breaking points, {f}" for f in forms) + " |", "|---" * (1 + len(forms)) + "|"]
    for n in range(2, n_flyers + 1):
        rows.append(f"| {n} | " + " | ".join(", ".join(f"{b:.10f}" for b in runs[f].breaking_points[n - 1])
                                              for f in forms) + " |")
    return table(rows, name=name, caption=caption)


def closed_loop(gaps: dict, t, d: float) -> Plot:
    """Gap errors of separation-preserving flapping fed back into ``simulate`` (figure ``formulations_closed_loop``).

    Parameters
    ----------
    gaps : dict
        ``(formulation, rtol) -> ndarray (N-1, M)``: the gaps of each closed-loop run at the times ``t``
        (``SimulationResult.gaps(t)``, or ``ConvergenceStudy.gaps`` of a study that kept them).
    t : array, shape (M,)
        Sample times.
    d : float
        The spacing the flapping preserves.

    Returns
    -------
    Plot
        Left: :math:`|d_n(t)-d|` of every gap of the iterative run at the tightest tolerance; right: the
        largest deviation over the chain of every run (solid: tightest tolerance, dashed: the others).
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    _check_forms(gaps, "gaps")
    t = np.asarray(t, dtype=float)
    r_tight = min(r for _, r in gaps)
    if ("iterative", r_tight) not in gaps:
        raise ValueError(f"gaps must hold the iterative run at the tightest tolerance {r_tight:g}; got {list(gaps)}")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.9), sharey=True)
    dev = np.abs(np.asarray(gaps[("iterative", r_tight)]) - d)
    n_flyers = dev.shape[0] + 1
    cmap = plt.get_cmap("viridis")
    for k in range(n_flyers - 1):
        axes[0].semilogy(t, np.maximum(dev[k], _FLOOR), color=cmap(k / max(n_flyers - 2, 1)), lw=0.8)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(2, n_flyers))
    cb = fig.colorbar(sm, ax=axes[0], label="flyer $n$", pad=0.02)
    cb.locator = MaxNLocator(integer=True)
    cb.update_ticks()
    axes[0].set_title(f"iterative, rtol = {number(r_tight, 1)}: every gap")
    data = {"t": t}
    for (f, r), g in gaps.items():
        m = np.max(np.abs(np.asarray(g) - d), axis=0)
        data[f"max_dev_{f}_rtol{r:.0e}"] = m
        axes[1].semilogy(t, np.maximum(m, _FLOOR), color=FORMS[f][0], ls="-" if r == r_tight else "--", lw=1.3,
                         label=f"{f}, rtol = {number(r, 1)}")
    axes[1].set_title("largest gap error over the chain")
    axes[1].legend(loc="upper center", fontsize=9.5, ncol=2, columnspacing=0.8, handlelength=1.5)
    axes[0].set_ylabel(r"$|d_n(t)-d|$")
    for ax in axes:
        ax.set_xlabel("$t$ (periods)")
        ax.set_ylim(1e-16, 1e-2)
    return Plot(fig, data)


def largest_gap_errors(gaps: dict, d: float) -> dict:
    """``(formulation, rtol) -> max_{n,t}|d_n(t)-d|`` of each run of :func:`closed_loop` (its gaps)."""
    _check_forms(gaps, "gaps")
    return {k: float(np.max(np.abs(np.asarray(v) - d))) for k, v in gaps.items()}


def differences(cases: dict) -> Plot:
    """Iterative against delay formulation on each problem (figure ``formulations_difference``).

    ``cases`` maps a panel title to a :class:`~flapping_formations.solvers.simulation.FormulationComparison`
    (four panels, two by two).  Grey: every gap's difference; blue: the largest.  A problem with a target
    gap also shows the iterative run's deviation from it (red) and the exponentials fitted to both (dotted);
    dotted verticals mark a collision.
    """
    import matplotlib.pyplot as plt

    _check_forms(cases, "cases")
    if len(cases) > 4:
        raise ValueError(f"cases must hold at most 4 problems (a two-by-two figure); got {len(cases)}")
    blue, red = COLORS["in"], COLORS["out"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.2))
    data = {}
    for ax, (name, c) in zip(axes.ravel(), cases.items()):
        key = name.split(",")[0].replace(" ", "_")
        for k in range(c.difference.shape[0]):
            ax.semilogy(c.t, np.maximum(c.difference[k], _FLOOR), color="0.55", lw=0.6,
                        label="each gap" if k == 0 else None)
        ax.semilogy(c.t, np.maximum(c.max_difference, _FLOOR), color=blue, lw=1.4,
                    label="largest difference between formulations")
        data[f"t_{key}_{len(data)}"] = c.t
        data[f"maxdiff_{key}_{len(data)}"] = c.max_difference
        if c.growth_rate_deviation is not None:
            ax.semilogy(c.t, c.deviation, color=red, lw=1.2, label=r"$\max_n|d_n-d|$ (iterative)")
            for rate, win, ref in ((c.growth_rate_deviation, c.fit_window_deviation, c.deviation),
                                   (c.growth_rate_difference, c.fit_window_difference, c.max_difference)):
                s = np.linspace(*win, 50)
                y0 = np.interp(win[0], c.t, ref)
                ax.semilogy(s, y0 * np.exp(rate * (s - win[0])), ":", color="k", lw=1.8)
            ax.text(0.03, 0.96, f"fitted rates: deviation {c.growth_rate_deviation:.3f}, "
                    f"difference {c.growth_rate_difference:.3f} per period",
                    transform=ax.transAxes, va="top", fontsize=10.5)
        else:
            ax.axhline(1e-9, color="k", ls="--", lw=0.8, label="$10^{-9}$")
        if c.iterative.outcome != "completed":
            ax.axvline(c.iterative.event_time, color=blue, ls=":", lw=1)
            ax.axvline(c.delay.event_time, color=red, ls=":", lw=1)
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("$t$ (periods)")
        ax.set_ylim(1e-16, 1e3)
        ax.legend(loc="upper right" if c.growth_rate_deviation is None else "lower right", fontsize=10.5)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$|d_n^{\rm iter}-d_n^{\rm delay}|$")
    return Plot(fig, data)


def cross_check_table(cases: dict, collocation: dict, *, name: str, caption: str):
    """Outcomes, largest gap differences and fitted growth rates of each problem of :func:`differences`.

    ``collocation`` maps the same names to the collocation run of each problem (compared with the delay run
    up to the earlier end of the two).
    """
    _check_forms(cases, "cases")
    missing = [k for k in cases if k not in collocation]
    if missing:
        raise ValueError(f"collocation must hold a run for every case; {missing} are missing")
    rows = ["| problem | status | iterative vs delay | collocation vs delay | growth rate of the difference | growth rate "
            "of the deviation |", "|---|---|---|---|---|---|"]
    for key, c in cases.items():
        col = collocation[key]
        tc = c.t[c.t <= min(col.t_end, c.delay.t_end)]
        dc = np.max(np.abs(col.gaps(tc) - c.delay.gaps(tc)))
        rows.append(f"| {key} | {c.iterative.outcome.value} / {c.delay.outcome.value} / {col.outcome.value} | "
                    f"{number(np.max(c.max_difference), 2)} | {number(dc, 2)} | "
                    f"{_rate(c.growth_rate_difference)} | {_rate(c.growth_rate_deviation)} |")
    return table(rows, name=name, caption=caption)


def _rate(x):
    return "—" if x is None else f"{x:.3f}"


def _minor_ticks(ax, labelled: bool):
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter

    ax.yaxis.set_minor_formatter(NullFormatter())
    lo, hi = ax.get_xlim()
    # labelled ticks between the powers of ten: at 2 and 5 times them on a short axis, at 3 times
    # them on a longer one (where 2 and 5 would run into each other), none beyond 2.5 decades
    span = np.log10(hi / lo)
    ax.xaxis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0) if span <= 1.2 else (3.0,)))
    ax.xaxis.set_minor_formatter(NullFormatter() if not labelled or span > 2.5 else
                                 LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(10, 10)))
    ax.tick_params(axis="x", which="minor", labelsize=10.5)


def convergence(studies: dict) -> Plot:
    """Gap error against tolerance, right-hand-side evaluations and wall time (figure ``formulations_convergence``).

    ``studies`` maps a row title (its part before the first comma names the data columns) to a
    :class:`~flapping_formations.solvers.simulation.ConvergenceStudy` of the three formulations; one row each.
    """
    import matplotlib.pyplot as plt

    _check_forms(studies, "studies")
    fig, axes = plt.subplots(len(studies), 3, figsize=(11, 3.5 * len(studies)), squeeze=False)
    data = {"rtol": np.array(sorted(next(iter(studies.values())).rtols, reverse=True))}
    for row, (key, st) in zip(axes, studies.items()):
        tag = key.split(",")[0].replace(" ", "_")
        for f, (col, mk) in FORMS.items():
            row[0].loglog(st.rtols, st.error[f], mk + "-", color=col, label=f)
            row[1].loglog(st.flyer_evaluations[f], st.error[f], mk + "-", color=col, label=f)
            row[2].loglog(st.wall_time[f], st.error[f], mk + "-", color=col, label=f)
            data[f"error_{f}_{tag}"] = st.error[f]
            data[f"evals_{f}_{tag}"] = st.flyer_evaluations[f]
            data[f"wall_{f}_{tag}"] = st.wall_time[f]
        row[0].loglog(st.rtols, st.rtols, "k:", lw=1, label="error = rtol")
        row[0].set_ylabel(f"{key}\ngap error", fontsize=10.5)
        row[0].set_xlabel("rtol")
        row[1].set_xlabel("single-flyer RHS evaluations")
        row[2].set_xlabel("wall time (s)")
        row[0].legend(fontsize=10.5)
        for ax in row:
            _minor_ticks(ax, labelled=ax is not row[0])
    return Plot(fig, data)


def work_table(studies: dict, targets):
    """The work each formulation needs for each gap error of ``targets`` (a Markdown table, unnumbered).

    Rows: each study and target the three formulations reach; columns: single-flyer evaluations and wall time.
    """
    from IPython.display import Markdown

    _check_forms(studies, "studies")
    lines = []
    for key, st in studies.items():
        for target in sorted(set(targets), reverse=True):
            w = st.work_to_reach(target)
            s = st.work_to_reach(target, "wall_time")
            if None in w.values():
                continue
            lines.append(f"| {key} | {number(target, 1)} | " + " / ".join(f"{w[f]:.0f}" for f in FORMS)
                         + " | " + " / ".join(f"{s[f]:.3f}" for f in FORMS) + " |")
    return Markdown("| problem | gap error | evaluations: iterative / delay / collocation | wall time in s: iterative / "
                    "delay / collocation |\n|---|---|---|---|\n" + "\n".join(lines))


def work_ratios(study, target: float) -> dict:
    """The ratios the chapter quotes at the gap error ``target`` of one study.

    ``evaluations`` and ``wall``: delay over iterative formulation; ``fastest``: the formulation of least
    wall time; ``collocation``: its wall time over that of the faster stepper (iterative or delay).
    """
    w = study.work_to_reach(target)
    s = study.work_to_reach(target, "wall_time")
    wall = {f: s[f] if s[f] is not None else np.inf for f in FORMS}
    return {"evaluations": w["delay"] / w["iterative"], "wall": s["delay"] / s["iterative"],
            "fastest": min(FORMS, key=lambda f: wall[f]),
            "faster_stepper": "delay" if s["delay"] < s["iterative"] else "iterative",
            "collocation": wall["collocation"] / min(wall["iterative"], wall["delay"])}
