r"""Waves along a chain of followers (SymPy): the transfer of a perturbation from flyer to flyer.

Linearisation
    Follower :math:`n`'s thrust is :math:`2\gamma B^2`, :math:`B=V_n(t)-V_{n-1}(s)e^{-(t-s)/\chi}`,
    with the earlier time :math:`s` fixed by :math:`X_{n-1}(s)=X_n(t)`.  Perturbing both
    positions, :math:`X_n\to X_n+x_n`, :math:`X_{n-1}\to X_{n-1}+x_{n-1}`, and differentiating the
    implicit definition of :math:`s` gives the thrust change
    :math:`-k(t)\,[x_n(t)-x_{n-1}(s)]`: the two displacements enter with the same coefficient,
    :math:`k=-4\gamma B\,\partial_sB/U_{n-1}(s)` (a rigid shift of both flyers is neutral).
Averaged transfer
    With the period means :math:`\bar k`, :math:`\bar c` (damping :math:`\tfrac32\gamma\sqrt{U}`)
    and a constant delay :math:`\Delta`, the Laplace transform of
    :math:`\ddot x_n+\bar c\dot x_n+\bar kx_n=\bar kx_{n-1}(t-\Delta)` gives the transfer
    :math:`H(s)`, its gain :math:`|H(i\omega)|`, the amplified band, the peak gain and its
    frequency, and the transforms of the first two gap perturbations for the initial value
    problem of :func:`flapping_formations.beyond.passive.chain_run`.
"""

from __future__ import annotations

import sympy as sp

from . import Derived, chi, derivation, gamma, is_zero, t

__all__ = ["derived", "linearisation", "transfer"]

kk = sp.Symbol("k", positive=True)          # mean stiffness (restoring)
cc = sp.Symbol("c", positive=True)          # mean damping
Delta = sp.Symbol("Delta", positive=True)   # mean delay
w = sp.Symbol("omega", positive=True)
s = sp.Symbol("s")
eps = sp.Symbol("epsilon", real=True)


Vn_, Vu_, dVu_, Uu_, lag_ = sp.symbols("V_n V_up dV_up U_up lag", real=True)


@derivation
def linearisation() -> dict:
    r"""Thrust change for displacements of flyer n (``a``) and of its upstream neighbour (``b``).

    The earlier time is defined implicitly, :math:`X_{up}(s)+b=X_n(t)+a`; the thrust
    :math:`2\gamma B(t,s)^2` is differentiated through it.  Returns the two coefficients (equal
    and opposite), the stiffness :math:`k` with thrust change :math:`-k(a-b)`, and ``k`` in
    plain symbols for lambdify.
    """
    sS = sp.Symbol("s", real=True)
    a, b, Xn = sp.symbols("a b X_n", real=True)
    Xup, Vup, Vn = sp.Function("X_up"), sp.Function("V_up"), sp.Function("V_n")
    implicit = Xup(sS) + b - Xn - a
    ds_da = -sp.diff(implicit, a) / sp.diff(implicit, sS)
    ds_db = -sp.diff(implicit, b) / sp.diff(implicit, sS)
    thrust = 2 * gamma * (Vn(t) - Vup(sS) * sp.exp(-(t - sS) / chi)) ** 2
    ca = sp.diff(thrust, sS) * ds_da
    cb = sp.diff(thrust, sS) * ds_db
    k = -ca
    plain = k.subs(sp.Derivative(Xup(sS), sS), Uu_).subs(sp.Derivative(Vup(sS), sS), dVu_)
    plain = plain.subs({Vup(sS): Vu_, Vn(t): Vn_}).subs(t - sS, lag_)
    plain = sp.simplify(plain.subs(sS, t - lag_))
    return dict(coeff_own=ca, coeff_up=cb, opposite=is_zero(ca + cb), k=k, k_plain=plain)


@derivation
def transfer() -> dict:
    r"""Averaged transfer :math:`H(s)`, gain, band, peak; transforms of the first gap perturbations."""
    H = kk * sp.exp(-s * Delta) / (s**2 + cc * s + kk)
    gain2 = sp.simplify(kk**2 / ((kk - w**2)**2 + cc**2 * w**2))
    check_gain = is_zero(sp.simplify(H.subs(s, sp.I * w) * sp.conjugate(H.subs(s, sp.I * w))) - gain2)
    W2 = sp.Symbol("W", positive=True)              # omega^2
    g2w = gain2.subs(w, sp.sqrt(W2))
    band_edge = [r for r in sp.solve(sp.Eq(g2w, 1), W2) if r != 0][0]   # |H| = 1 at W = band_edge
    w_peak2 = sp.solve(sp.diff(1 / g2w, W2), W2)[0]
    g_peak = sp.sqrt(sp.factor(sp.simplify(g2w.subs(W2, w_peak2))))
    # initial-value problem: flyer 2 starts eps further back (x_2(0) = -eps, x_2'(0) = 0), leader fixed;
    # flyers n >= 3 moved with it (y_n = x_n + eps has zero history); y_2 = x_2 + eps
    X2 = sp.Symbol("X2")
    X2s = sp.solve(sp.Eq(s**2 * X2 - s * (-eps) + cc * (s * X2 - (-eps)) + kk * X2, 0), X2)[0]
    D2 = sp.simplify(-X2s)                         # gap 2 deviation: x_1 - x_2 = -x_2
    Y2 = sp.simplify(X2s + eps / s)
    D3 = sp.simplify((1 - H) * Y2)                 # gap 3: y_2 - y_3, y_3 = H y_2
    return dict(H=H, gain2=gain2, gain_ok=check_gain, band_edge=band_edge, w_peak2=w_peak2, g_peak=g_peak,
                D2=D2, Y2=Y2, D3=D3)


# the names derived() returns, so that symbolic.derived(name) asks this module without deriving the ones before it
NAMES = frozenset({"chain_stiffness", "chain_gain", "chain_band_edge", "chain_peak_frequency", "chain_peak_gain",
                   "chain_H", "chain_D2", "chain_D3"})


def derived() -> dict[str, Derived]:
    tr = transfer()
    lin = linearisation()
    recs = [
        Derived("chain_stiffness", lin["k_plain"], (gamma, chi, Vn_, Vu_, dVu_, Uu_, lag_),
                "Stiffness k(t) of a follower about its orbit: thrust change -k (x_n - x_{n-1}(s))"),
        Derived("chain_gain", sp.sqrt(tr["gain2"]), (w, kk, cc), "|H(i omega)| of the averaged flyer-to-flyer transfer"),
        Derived("chain_band_edge", sp.sqrt(tr["band_edge"]), (kk, cc),
                "Upper edge of the amplified band, |H| > 1 for 0 < omega < edge (real iff 2k > c^2)",
                domain=2 * kk > cc**2),
        Derived("chain_peak_frequency", sp.sqrt(tr["w_peak2"]), (kk, cc), "Frequency of the largest gain", domain=2 * kk > cc**2),
        Derived("chain_peak_gain", tr["g_peak"], (kk, cc), "Largest gain max |H(i omega)| (if 2k > c^2)",
                domain=2 * kk > cc**2),
        Derived("chain_H", tr["H"], (s, kk, cc, Delta), "Averaged transfer H(s) of a gap perturbation"),
        Derived("chain_D2", tr["D2"], (s, kk, cc, eps), "Laplace transform of the first follower's gap deviation"),
        Derived("chain_D3", tr["D3"], (s, kk, cc, Delta, eps), "Laplace transform of the second follower's gap deviation"),
    ]
    return {r.name: r for r in recs}
