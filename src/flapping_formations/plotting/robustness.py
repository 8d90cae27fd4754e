"""Tables of the robustness chapter: checks of the delayed operator, first-order lags and noise ensembles.

Each function takes what ``beyond.robustness`` returned to the chapter and gives a numbered table
(:func:`flapping_formations.plotting.tables.table`) or, for :func:`losses_text`, one sentence of MyST Markdown.
"""

from __future__ import annotations

from .figures import number
from .tables import table

__all__ = ["check_table", "lag_table", "noise_table", "losses_text"]


def check_table(checks, *, name: str, caption: str):
    """The three checks of an :class:`~flapping_formations.beyond.robustness.OperatorChecks`, one row each point."""
    rows = ["| check | $d$ | $\\sigma_2$ | $\\tau$ | $\\tau_a$ | value |", "|---|---|---|---|---|---|"]
    for d, s, diff in checks.no_delay:
        rows.append(f"| no delay vs two-flyer block: max abs difference of the multipliers | {d:g} | {s:+d} | 0 | 0 | "
                    f"{number(diff, 2)} |")
    d0, s0, delay0 = checks.convergence
    rows.append(f"| convergence: fitted order of the leading multiplier, $n$ = {', '.join(map(str, checks.conv_steps))} | "
                f"{d0:g} | {s0:+d} | {delay0:g} | 0 | {checks.order:.2f} |")
    for d, s, delay, lag, growth, log_mu in checks.runs:
        rows.append(f"| nonlinear growth per period vs $\\log\\max\\lvert\\mu\\rvert$ | {d:g} | {s:+d} | {delay:g} | {lag:g} | "
                    f"{growth:+.4f} vs {log_mu:+.4f} |")
    return table(rows, name=name, caption=caption)


def lag_table(points, max_abs: dict, lost: dict, *, name: str, caption: str):
    r"""Largest multiplier at each first-order lag and point, and the lag at which each point loses stability.

    ``points`` are the ``(d, sigma)`` pairs, ``max_abs`` maps a lag :math:`\tau_a` to the list of
    :math:`\max|\mu|` at the points, ``lost`` maps each point to the lag of lost stability (None: not
    below 2, from :func:`flapping_formations.beyond.robustness.lag_boundary`).
    """
    rows = ["| $\\tau_a$ | " + " | ".join(f"$\\max\\lvert\\mu\\rvert$, $d={d:g}$, $\\sigma_2={int(s):+d}$" for d, s in points)
            + " |", "|---|" + "---|" * len(points)]
    for ta, mx in max_abs.items():
        rows.append(f"| {ta:g} | " + " | ".join(f"{v:.4f}" + ("" if v < 1 else " (unstable)") for v in mx) + " |")
    rows.append("| stability lost at $\\tau_a$ | " + " | ".join("not below 2" if v is None else f"{v:.4f}"
                                                               for v in lost.values()) + " |")
    return table(rows, name=name, caption=caption)


def noise_table(outcomes, *, name: str, caption: str):
    """Loss probability with its 95 % interval per configuration (rows) and noise level (columns).

    ``outcomes`` are :class:`~flapping_formations.beyond.robustness.NoiseOutcomes` at the same levels.
    """
    etas = outcomes[0].eta
    rows = ["| configuration | " + " | ".join(f"$\\eta={e:g}$" for e in etas) + " |", "|---|" + "---|" * len(etas)]
    for o in outcomes:
        rows.append(f"| {o.kind}, $N={o.n_flyers}$, $d={o.d:.4g}$ | " + " | ".join(
            f"{p:.2f} [{lo:.2f}, {hi:.2f}]" for p, (lo, hi) in zip(o.p_loss, o.ci_loss)) + " |")
    return table(rows, name=name, caption=caption)


def losses_text(outcomes) -> str:
    """Collisions and break-ups of each configuration at the largest noise level, as one clause per configuration."""
    return "; ".join(f"{o.kind} ($N={o.n_flyers}$, $d={o.d:.3g}$): {int(o.collisions[-1])} collisions and "
                     f"{int(o.breakups[-1])} break-ups among {o.n_members} members" for o in outcomes)
