"""Tables of chain trade-offs (the cost-and-margin chapter): results of ``beyond.tradeoff`` as numbered tables.

Each function takes the :class:`~flapping_formations.beyond.tradeoff.ChainTradeoffs` mapping (chain
length -> :class:`~flapping_formations.beyond.tradeoff.ChainTradeoff`) a chapter computed, and the
table's ``name`` and ``caption`` (see :func:`flapping_formations.plotting.tables.table`).
"""

from __future__ import annotations

import numpy as np

from .figures import number
from .tables import table

__all__ = ["search_table", "cheapest_table", "price_table", "gap_margin_table", "sign_choice_table"]


def search_table(results, *, name: str, caption: str):
    """Per chain length: gaps, stable chains, gaps with two or more, most at one gap, blocks, RK4 error."""
    rows = ["| $N$ | gaps | stable chains | gaps with two or more | most at one gap | blocks integrated | RK4 error (front) |",
            "|---|---|---|---|---|---|---|"]
    for n, r in results.items():
        rows.append(f"| {n} | {r.d_values.size} | {r.cost.size} | {int(np.sum(r.n_stable > 1))} | {int(r.n_stable.max())} | "
                    f"{r.n_blocks} | {number(r.rk4_error, 1)} |")
    return table(rows, name=name, caption=caption)


def cheapest_table(results, *, name: str, caption: str):
    """Per chain length: the cheapest stable chain (gap, kind), its cost and margin."""
    rows = ["| $N$ | cheapest stable chain | its cost | its margin |", "|---|---|---|---|"]
    for n, r in results.items():
        i0 = r.cheapest()
        rows.append(f"| {n} | $d={r.d[i0]:.4f}$, {r.strategies()[i0]} | {r.cost[i0]:.4f} | {r.margin[i0]:.4f} |")
    return table(rows, name=name, caption=caption)


def price_table(results, margin_targets, *, name: str, caption: str):
    r"""Per chain length: extra cost (and per cent of the cheapest) for a margin of at least each target,
    for the ceiling, and the gap shift from the cheapest chain to the cheapest one at the ceiling."""
    price = ["| $N$ | " + " | ".join(f"$m\\ge{t:g}$" for t in margin_targets) + " | $m=m_{\\max}$ | gap shift to $m_{\\max}$ |",
             "|---" * (3 + len(margin_targets)) + "|"]
    for n, r in results.items():
        i0, i1 = r.cheapest(), int(r.front[-1])
        reach = [t for t in margin_targets if t <= r.margin[i1]]
        pc = [f"{number(p, 3)} ({100 * p / r.cost[i0]:.1f} %)" for p in r.premium(reach + [r.margin[i1]])]
        cells = pc[:-1] + ["unreachable"] * (len(margin_targets) - len(reach)) + pc[-1:]
        price.append(f"| {n} | " + " | ".join(cells) + f" | {r.d[i1] - r.d[i0]:+.4f} |")
    return table(price, name=name, caption=caption)


def gap_margin_table(results, margins, gap_targets, *, name: str, caption: str):
    r"""Per chain length: gap margins of the cheapest chain and of the cheapest at the ceiling, and the extra
    cost (per cent of the cheapest) of the cheapest chain whose gap margin is at least each target.

    ``margins`` maps chain length -> :class:`~flapping_formations.beyond.tradeoff.GapMargins`.
    """
    rows = ["| $N$ | gap margin of the cheapest | of the cheapest at the ceiling | "
            + " | ".join(f"$\\delta\\ge{t:g}$" for t in gap_targets) + " |", "|---" * (3 + len(gap_targets)) + "|"]
    for n, r in results.items():
        g, i0 = margins[n], r.cheapest()
        cells = []
        for t in gap_targets:
            c = g.min_cost(r, t)
            cells.append("unreachable" if not np.isfinite(c)
                         else f"{number(c - r.cost[i0], 3)} ({100 * (c / r.cost[i0] - 1):.0f} %)")
        rows.append(f"| {n} | {g.margin[i0]:.4f} | {g.margin[int(r.front[-1])]:.4f} | " + " | ".join(cells) + " |")
    return table(rows, name=name, caption=caption)


def sign_choice_table(results, *, name: str, caption: str):
    """Per chain length: gaps with several stable sequences, where the cheapest is not the most stable, and the
    largest margin gain there with its extra cost."""
    rows = ["| $N$ | gaps with several stable sequences | of which the cheapest is not the most stable | "
            "largest margin gain there | its extra cost |", "|---|---|---|---|---|"]
    for n, r in results.items():
        g = r.per_gap()
        multi = r.n_stable[r.n_stable > 0] > 1
        diff = multi & (g["safest"] != g["cheapest"])
        if np.any(diff):
            k = int(np.argmax(np.where(diff, g["margin_gain"], -np.inf)))
            rows.append(f"| {n} | {int(multi.sum())} | {int(diff.sum())} | {g['margin_gain'][k]:.4f} (at $d={g['d'][k]:.4f}$) | "
                        f"{number(g['cost_premium'][k], 3)} |")
        else:
            rows.append(f"| {n} | {int(multi.sum())} | 0 | none | none |")
    return table(rows, name=name, caption=caption)
