r"""Separation-preserving flapping: closed forms derived from the recursion.

With the leader's flapping :math:`V_1=\cos2\pi t` and the earlier times
:math:`t_{j+1}(t)=X_1^{-1}(X_1(t)-jd)`, the separation-preserving velocities are

.. math::  V_n(t)=\sum_{j=0}^{n-1}\sigma_{n-j}V_1(t_{j+1})\,e^{-(t-t_{j+1})/\chi}.

Leading order in :math:`R`
    :math:`t_{j+1}=t-j\tilde d`, :math:`\tilde d=d/(1+C)`; the sum is geometric in
    :math:`z=e^{-\tilde d(1/\chi+2\pi i)}`, which gives :math:`J_n` (in phase),
    :math:`Q_n` (out of phase, :math:`\sigma_m=(-1)^{m+1}`), their limits and the transfer
    factor of each Fourier mode :math:`k` of a general leader.  The limits are also obtained
    as fixed points of the recursion (:math:`J=1+zJ`, :math:`P=1-zP` for the sign-modified
    out-of-phase amplitude).
First order in :math:`R`
    :math:`t_{j+1}=t-j\tilde d+R\tau_1(j)` with :math:`\tau_1` from the first-order
    kinematics of :mod:`~flapping_formations.symbolic.solo` (``t2_first`` with
    :math:`d\to jd`).  :math:`V_n^{(1)}=\partial_R V_n|_{R=0}` is computed both with the
    weight perturbed, :math:`e^{-(t-t_{j+1})/\chi}=e^{-j\tilde d/\chi}(1+R\tau_1/\chi)`, and in
    the paper's :math:`\chi\to\infty` version (weight 1).  Written as a Laurent polynomial in
    :math:`Z=e^{2\pi it}`, each harmonic is a geometric sum in :math:`j`, summed in closed form.

``C`` is kept fixed inside :math:`1+C` (it is :math:`O(R^2)`), as in the paper.
"""

from __future__ import annotations


import sympy as sp

from ..model.equations import ExponentialWake
from . import Cc, Derived, chi, derivation, n, phi, t
from . import solo as _solo

__all__ = ["derived", "numeric", "leading_order", "first_order", "dt", "k", "j", "geometric_identity"]

dt = sp.Symbol("tilde_d", positive=True)       # d~ = d/(1+C) (more generally d / mean speed)
k = sp.Symbol("k", integer=True)               # Fourier mode of the leader
j = sp.Symbol("j", integer=True, nonnegative=True)
_zeta = sp.Symbol("zeta")
_a, _th = sp.symbols("a theta", real=True)

# Laurent variables for the first-order harmonics: Z = e^{2 pi i t}, P = e^{i phi},
# W = e^{2 pi i d~}, E = e^{-d~/chi}.
_Z, _P, _W = sp.symbols("Z P W")
_E = sp.Symbol("E", positive=True)
_K = sp.Symbol("K", positive=True)          # 1 + C


def _generic(expr):
    """Replace SymPy's Piecewise for a geometric sum by its generic branch (ratio != 1)."""
    return expr.replace(lambda e: isinstance(e, sp.Piecewise), lambda e: e.args[-1][0])


def _alt(expr):
    r"""(-1)**m -> cos(pi m): equal for integer m, and real-valued for the lambdified checks."""
    return expr.replace(lambda e: e.is_Pow and e.base == -1, lambda e: sp.cos(sp.pi * e.exp))


def geometric_identity() -> sp.Expr:
    r""":math:`|1-e^{-a-i\theta}|^2-2e^{-a}(\cosh a-\cos\theta)`, which simplifies to 0."""
    lhs = sp.expand((1 - sp.exp(-_a - sp.I * _th)) * (1 - sp.exp(-_a + sp.I * _th)))
    rhs = 2 * sp.exp(-_a) * (sp.cosh(_a) - sp.cos(_th))
    return sp.expand(sp.expand((lhs - rhs).rewrite(sp.exp)), power_exp=True)


def _abs2_ratio(num_a, num_th, den_a, den_th):
    r""":math:`|1-e^{-a_1-i\theta_1}|^2/|1-e^{-a_2-i\theta_2}|^2` in the cosh/cos form."""
    f = lambda a_, th_: 2 * sp.exp(-a_) * (sp.cosh(a_) - sp.cos(th_))  # noqa: E731
    return sp.powsimp(f(num_a, num_th) / f(den_a, den_th))


@derivation
def leading_order() -> dict:
    """Leading-order (t_{j+1} = t - j d~) amplitudes, limits and transfer factors (SymPy objects)."""
    ichi = sp.Symbol("iota", nonnegative=True)       # 1/chi; chi -> oo is iota -> 0
    to_chi = {ichi: 1 / chi}
    z = sp.exp(-dt * (ichi + 2 * sp.pi * sp.I))       # ratio per flyer of mode 1
    zk = sp.exp(-dt * (ichi + 2 * sp.pi * sp.I * k))  # ratio per flyer of mode k
    # geometric sums over j = 0..n-1 of sigma_{n-j} zeta^j (sigma_m = 1, or (-1)^(m+1))
    S_in = _generic(sp.summation(_zeta**j, (j, 0, n - 1)))
    S_out = sp.expand_power_base(_generic(sp.summation((-1) ** (n - j + 1) * _zeta**j, (j, 0, n - 1))),
                                 force=True)
    J_n_i, Q_n_i = S_in.subs(_zeta, z), S_out.subs(_zeta, z)
    J_n, Q_n = J_n_i.subs(to_chi), Q_n_i.subs(to_chi)
    E2 = sp.exp(2 * sp.pi * sp.I * t)
    # V_n^(0) = sum_j sigma_{n-j} cos(2 pi (t - j d~)) e^{-j d~/chi} = Re(J_n e^{2 pi i t})
    V0 = sp.re(sp.expand_complex(J_n * E2))
    V0_out = sp.re(sp.expand_complex(Q_n * E2))
    # |J_n|^2 from |1 - e^{-a - i theta}|^2 = 2 e^{-a}(cosh a - cos theta)
    abs_J_n_sq = _abs2_ratio(n * dt / chi, 2 * sp.pi * n * dt, dt / chi, 2 * sp.pi * dt)
    # fixed points of the recursion: J = 1 + z J (in phase); P = 1 - z P (sign-modified out of phase)
    Js, Ps = sp.symbols("J_s P_s")
    J_inf_i = sp.solve(sp.Eq(Js, 1 + z * Js), Js)[0]
    Q_inf_i = sp.solve(sp.Eq(Ps, 1 - z * Ps), Ps)[0]
    J_inf, Q_inf = J_inf_i.subs(to_chi), Q_inf_i.subs(to_chi)
    abs_J_inf_sq = 1 / (2 * sp.exp(-dt / chi) * (sp.cosh(dt / chi) - sp.cos(2 * sp.pi * dt)))
    # |1 + e^{-a - i theta}|^2 = |1 - e^{-a - i (theta + pi)}|^2
    abs_Q_inf_sq = 1 / (2 * sp.exp(-dt / chi) * (sp.cosh(dt / chi) + sp.cos(2 * sp.pi * dt)))
    # distance to the limit: J_n - J_inf = -z^n/(1 - z), so |J_n - J_inf| = e^{-n d~/chi}/|1 - z|
    J_rem = sp.cancel(sp.expand(J_n - J_inf, power_exp=True))
    Q_rem = sp.cancel(sp.expand((-1) ** (n + 1) * Q_n - Q_inf, power_exp=True))
    # chi -> oo (iota -> 0): the expressions are continuous there
    J_n_chi, Q_n_chi = J_n_i.subs(ichi, 0), Q_n_i.subs(ichi, 0)
    V0_chi = sp.re(sp.expand_complex(J_n_chi * E2))
    V0_out_chi = sp.re(sp.expand_complex(Q_n_chi * E2))
    # general leader: mode k
    G_n, G_out_n = S_in.subs(_zeta, zk).subs(to_chi), S_out.subs(_zeta, zk).subs(to_chi)
    G_inf = sp.solve(sp.Eq(Js, 1 + zk * Js), Js)[0].subs(to_chi)
    G_out_inf = sp.solve(sp.Eq(Ps, 1 - zk * Ps), Ps)[0].subs(to_chi)
    # large separation: |z| = e^{-d~/chi} -> 0, and J_n (a polynomial in z) -> its value at z = 0
    J_far = S_in.subs(_zeta**n, 0).subs(_zeta, 0)
    return dict(z=z.subs(to_chi), J_n=J_n, Q_n=Q_n, V0=V0, V0_out=V0_out, abs_J_n_sq=abs_J_n_sq, J_inf=J_inf,
                Q_inf=Q_inf, abs_J_inf_sq=abs_J_inf_sq, abs_Q_inf_sq=abs_Q_inf_sq, J_rem=J_rem, Q_rem=Q_rem,
                J_n_chi=J_n_chi, Q_n_chi=Q_n_chi, V0_chi=V0_chi, V0_out_chi=V0_out_chi,
                G_n=G_n, G_out_n=G_out_n, G_inf=G_inf, G_out_inf=G_out_inf, J_far=J_far,
                sum_in=S_in, sum_out=S_out)


def _laurent(expr):
    """exp(linear in t, phi, j) -> monomials in Z, P, W**j, E**j (everything else kept)."""
    def conv(arg):
        arg = sp.expand(arg)
        ct, cp, cj = (sp.expand(sp.diff(arg, s)) for s in (t, phi, j))
        rest = sp.expand(arg - ct * t - cp * phi - cj * j)
        u = sp.expand(cj / dt)
        mW = sp.cancel(u.coeff(sp.I) / (2 * sp.pi))
        mE = -u.coeff(1 / chi)
        assert sp.expand(u - mW * 2 * sp.pi * sp.I + mE / chi) == 0, u
        return (_Z ** sp.cancel(ct / (2 * sp.pi * sp.I)) * _P ** sp.cancel(cp / sp.I)
                * _W ** (mW * j) * _E ** (mE * j) * sp.exp(rest))
    # 1 + C is a monomial K while expanding, so that no sum hides Z in a denominator
    e = sp.expand(sp.expand(expr.subs(Cc, _K - 1)).rewrite(sp.exp))
    e = sp.expand(e.replace(lambda x: isinstance(x, sp.exp), lambda x: conv(x.args[0])))
    return e


def _to_time(expr):
    return expr.subs({_K: 1 + Cc, _Z: sp.exp(2 * sp.pi * sp.I * t), _P: sp.exp(sp.I * phi),
                      _W: sp.exp(2 * sp.pi * sp.I * dt), _E: sp.exp(-dt / chi)})


_SHIFT = 8          # multiply by Z**8 so that every harmonic is a non-negative power when collected


def _power_of_Z(key) -> int:
    if key == 1:
        return 0
    base, e = key.as_base_exp()
    assert base == _Z, key
    return int(e)


def _drop_n_powers(expr):
    """n -> oo of a closed-form geometric sum with |ratio| = E < 1: every power ratio**n -> 0."""
    return expr.replace(lambda e: e.is_Pow and e.exp.has(n) and e.base.has(_E), lambda e: sp.S.Zero)


@derivation
def first_order() -> dict:
    r"""First-order correction :math:`V_n^{(1)}` (finite :math:`\chi` and :math:`\chi\to\infty`)."""
    kin = _solo.kinematics()
    R = sp.Symbol("R", positive=True)
    # t_{j+1} = t - j d~ + R tau_1(j): the first-order earlier time with d -> j d = j d~ (1 + C)
    tau1 = kin["t2_first"].subs(_solo.d, j * dt * (1 + Cc))
    t_j = t - j * dt + R * tau1
    V1 = lambda s: sp.cos(2 * sp.pi * s)              # noqa: E731
    sig = {"in-phase": sp.S.One, "out-of-phase": (-1) ** (n - j + 1)}
    summand = {
        "finite": sp.diff(V1(t_j) * ExponentialWake.expr(t - t_j, chi), R).subs(R, 0),
        "chi_inf": sp.diff(V1(t_j), R).subs(R, 0),
    }
    out = dict(tau1=tau1, summand=summand)
    for version, s in summand.items():
        lau = _laurent(s)
        if version == "chi_inf":
            lau = lau.subs(_E, 1)
        shifted = sp.collect(sp.expand(lau * _Z**_SHIFT), _Z, evaluate=False)
        harmonics = {_power_of_Z(key) - _SHIFT: c for key, c in shifted.items()}
        out[f"harmonics_{version}"] = sorted(harmonics)
        for signs, sg in sig.items():
            coefs = {}
            for m, c in harmonics.items():
                if m < 0:      # c_{-m} = conj(c_m): the real signal needs m >= 0 only
                    continue
                coefs[m] = sum(_generic(sp.summation(term, (j, 0, n - 1)))
                               for term in sp.Add.make_args(sp.expand(sg * c)))
            Vn1 = _real_signal({m: _to_time(c) for m, c in coefs.items()})
            out[f"coef_{version}_{signs}"] = {m: _to_time(c) for m, c in coefs.items()}
            out[f"V1_{version}_{signs}"] = Vn1
            if version == "finite":
                sm = (-1) ** (n + 1) if signs == "out-of-phase" else 1
                lim = {m: _to_time(_drop_n_powers(sp.expand(sm * c))) for m, c in coefs.items()}
                out[f"coef_inf_{signs}"] = lim
                out[f"V1_inf_{signs}"] = _real_signal(lim)
    return out


def _real_signal(coefs):
    r""":math:`c_0+2\,\mathrm{Re}\sum_{m>0}c_me^{2\pi imt}` (a real signal from its m >= 0 coefficients)."""
    pos = sum(c * sp.exp(2 * sp.pi * sp.I * m * t) for m, c in coefs.items() if m > 0)
    return coefs.get(0, sp.S.Zero) + 2 * sp.re(pos, evaluate=False)


@derivation
def derived() -> dict[str, Derived]:
    lo = leading_order()
    fo = first_order()
    recs = [
        Derived("J_n", lo["J_n"], (dt, chi, n), "In-phase complex amplitude J_n of flyer n (leading order)"),
        Derived("abs_J_n_sq", lo["abs_J_n_sq"], (dt, chi, n), "|J_n|^2 in cosh/cos form"),
        Derived("J_inf", lo["J_inf"], (dt, chi), "J_inf = 1/(1 - exp(-d~(1/chi + 2 pi i)))"),
        Derived("abs_J_inf_sq", lo["abs_J_inf_sq"], (dt, chi), "|J_inf|^2"),
        Derived("abs_J_inf", sp.sqrt(lo["abs_J_inf_sq"]), (dt, chi), "|J_inf| (first-harmonic amplitude, in phase)"),
        Derived("Q_n", _alt(lo["Q_n"]), (dt, chi, n), "Out-of-phase complex amplitude Q_n of flyer n"),
        Derived("Q_inf", lo["Q_inf"], (dt, chi), "Q_inf = lim (-1)^(n+1) Q_n = 1/(1 + exp(-d~(1/chi + 2 pi i)))"),
        Derived("abs_Q_inf_sq", lo["abs_Q_inf_sq"], (dt, chi), "|Q_inf|^2"),
        Derived("abs_Q_inf", sp.sqrt(lo["abs_Q_inf_sq"]), (dt, chi), "|Q_inf| (first-harmonic amplitude, out of phase)"),
        Derived("V0_n", lo["V0"], (t, dt, chi, n), "Leading-order V_n^(0)(t), in phase"),
        Derived("V0_n_out", _alt(lo["V0_out"]), (t, dt, chi, n), "Leading-order V_n^(0)(t), out of phase"),
        Derived("V0_n_chi_inf", lo["V0_chi"], (t, dt, n), "Leading-order V_n^(0)(t), in phase, chi -> oo"),
        Derived("V0_n_out_chi_inf", _alt(lo["V0_out_chi"]), (t, dt, n),
                "Leading-order V_n^(0)(t), out of phase, chi -> oo"),
        Derived("transfer_factor", lo["G_n"], (k, dt, chi, n),
                "Factor multiplying the leader's c_k in flyer n, in phase (eq. CkCoefficientsVn with d~)"),
        Derived("transfer_factor_out", _alt(lo["G_out_n"]), (k, dt, chi, n), "Same, out of phase"),
        Derived("transfer_factor_inf", lo["G_inf"], (k, dt, chi), "Transfer factor of mode k for n -> oo, in phase"),
        Derived("transfer_factor_out_inf", lo["G_out_inf"], (k, dt, chi),
                "Transfer factor of mode k for the sign-modified out-of-phase limit"),
        Derived("V1_n", _alt((fo["V1_finite_in-phase"])), (t, dt, chi, n, phi, Cc),
                "First-order correction V_n^(1)(t) (coefficient of R), in phase, weight perturbed"),
        Derived("V1_n_out", _alt((fo["V1_finite_out-of-phase"])), (t, dt, chi, n, phi, Cc),
                "First-order correction V_n^(1)(t), out of phase (not sign-modified)"),
        Derived("V1_n_chi_inf", _alt((fo["V1_chi_inf_in-phase"])), (t, dt, n, phi, Cc),
                "First-order correction V_n^(1)(t), in phase, chi -> oo (the paper's version)"),
        Derived("V1_inf", (fo["V1_inf_in-phase"]), (t, dt, chi, phi, Cc),
                "First-order correction of V_inf(t), in phase"),
        Derived("V1_inf_out", (fo["V1_inf_out-of-phase"]), (t, dt, chi, phi, Cc),
                "First-order correction of the sign-modified out-of-phase limit"),
        Derived("V1_inf_coef_1", fo["coef_inf_in-phase"][1], (dt, chi, phi, Cc),
                "Complex Fourier coefficient of e^{2 pi i t} in V_inf^(1), in phase"),
        Derived("V1_inf_coef_3", fo["coef_inf_in-phase"][3], (dt, chi, phi, Cc),
                "Complex Fourier coefficient of e^{6 pi i t} in V_inf^(1), in phase"),
    ]
    return {r.name: r for r in recs}


# The shared lambdification (derives solo, then this module, as needed), re-exported for callers.
from . import numeric  # noqa: E402,F401
