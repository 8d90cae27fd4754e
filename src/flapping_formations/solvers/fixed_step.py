r"""Fixed-step engines: classical RK4 on a uniform (or given) grid over whole periods.

Where a fixed step is what the problem needs -- exact periodic shooting, monodromy matrices of
linear periodic blocks, delayed linear blocks read from a stored grid -- the scheme lives here,
an engine like the adaptive ones, and the analyses hand it their coefficients:

``monodromy_rk4``
    Monodromy matrices of :math:`\dot x=u,\ \dot u=\gamma(Fx-cu)` over one period, many at once
    (the Floquet maps, chains, goldilocks zones, the cost/margin trade-off).
``rk4_steps`` / ``default_steps``
    The step count of those monodromies (raised until :math:`h\gamma\max D'(U_1)\le1/2`).
``delay_march`` (with ``history_points``, ``delay_stencils`` and ``delay_lookback``)
    RK4 for :math:`y'=f(t,y,y(t-\tau))` on the grid :math:`t_j=j/n`, the delayed values read by
    Lagrange stencils from a ring buffer (the robustness chapter's lags, linear and nonlinear);
    ``history_points`` is the history it needs.
``delay_monodromy``
    The period map of delayed linear blocks around a loop with a Bloch twist (rings).
``period_rk4``
    One period of a follower behind a periodic upstream table in plain Python numbers (shooting for
    the passive lattice).

Each of them, and the chain engine (:func:`~flapping_formations.solvers.chain.run_chains`), takes
its steps with the one classical RK4 stepper ``rk4_step``; they differ only in how a stage reads
its delayed or tabulated values.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.equations import GAMMA_RANGE
from ..model.leader import Leader
from ..numerics.hermite import hermite
from ..numerics.validate import in_range, positive_int

__all__ = ["monodromy_rk4", "default_steps", "rk4_steps", "delay_stencils", "delay_lookback", "delay_march",
           "delay_monodromy", "period_rk4"]
# rk4_step (with STAGE_HALF_STEPS and Components) and history_points: the engines' internal API (plain
# names, not exported)


def monodromy_rk4(gamma, c_damp, F_at, n_steps, batch_shape, h=None):
    r"""Monodromy matrices of :math:`\dot x=u,\ \dot u=\gamma(F x-c\,u)` over [0, 1] by fixed-step RK4.

    Parameters
    ----------
    gamma : float
    c_damp : ndarray, shape (2 n_steps + 1, ...)
        :math:`c=D'(U_1)` on the half-step grid :math:`t_k=k/(2n)` (``c_damp[k]`` broadcastable to
        ``batch_shape``).
    F_at : callable
        ``F_at(k)`` returns :math:`F(t_k)` broadcastable to ``batch_shape``.
    n_steps : int
    batch_shape : tuple
    h : ndarray, shape (n_steps, ...), optional
        Step sizes of a non-uniform grid (``h[j]`` broadcastable to ``batch_shape``; they sum to 1);
        then ``c_damp[k]`` and ``F_at(k)`` belong to the nodes and midpoints of those steps
        (:func:`~flapping_formations.analysis.floquet.lag_grid`).  Default: the uniform step 1 / n_steps.

    Returns
    -------
    ndarray, shape batch_shape + (2, 2)
    """
    # RK4 applied to a linear system is the product of its step matrices
    # P = I + h/6 (A_1 + 2 C_2 + 2 C_3 + C_4),  C_2 = A_m (I + h/2 A_1),  C_3 = A_m (I + h/2 C_2),
    # C_4 = A_1' (I + h C_3),  A = [[0, 1], [a, b]],  a = gamma F,  b = -gamma c:
    # the same arithmetic as stepping both columns of M through the stages (equal to round-off),
    # done on the four entries of P (one array each) instead of on two state vectors per stage.
    h = 1.0 / n_steps if h is None else h
    uniform = np.ndim(h) == 0
    h_all = np.asarray(h)
    m00, m01 = np.ones(batch_shape), np.zeros(batch_shape)
    m10, m11 = np.zeros(batch_shape), np.ones(batch_shape)
    a1 = gamma * F_at(0)
    for j in range(n_steps):
        hj = h if uniform else h_all[j]
        h2, h6 = 0.5 * hj, hj / 6
        k0 = 2 * j
        am, a4 = gamma * F_at(k0 + 1), gamma * F_at(k0 + 2)
        b1, bm, b4 = -gamma * c_damp[k0], -gamma * c_damp[k0 + 1], -gamma * c_damp[k0 + 2]
        r, s = h2 * a1, 1.0 + h2 * b1                                   # I + h/2 A_1 = [[1, h/2], [r, s]]
        c2_00, c2_01, c2_10, c2_11 = r, s, am + bm * r, am * h2 + bm * s
        p, q, r, s = 1.0 + h2 * c2_00, h2 * c2_01, h2 * c2_10, 1.0 + h2 * c2_11
        c3_00, c3_01, c3_10, c3_11 = r, s, am * p + bm * r, am * q + bm * s
        p, q, r, s = 1.0 + hj * c3_00, hj * c3_01, hj * c3_10, 1.0 + hj * c3_11
        c4_10, c4_11 = a4 * p + b4 * r, a4 * q + b4 * s                 # C_4 = [[r, s], [c4_10, c4_11]]
        P00 = 1.0 + h6 * (2 * (c2_00 + c3_00) + r)
        P01 = h6 * (1.0 + 2 * (c2_01 + c3_01) + s)
        P10 = h6 * (a1 + 2 * (c2_10 + c3_10) + c4_10)
        P11 = 1.0 + h6 * (b1 + 2 * (c2_11 + c3_11) + c4_11)
        m00, m01, m10, m11 = P00 * m00 + P01 * m10, P00 * m01 + P01 * m11, P10 * m00 + P11 * m10, P10 * m01 + P11 * m11
        a1 = a4
    M = np.empty(batch_shape + (2, 2))
    M[..., 0, 0], M[..., 0, 1] = m00, m01
    M[..., 1, 0], M[..., 1, 1] = m10, m11
    return M


def default_steps(gamma):
    """RK4 steps per period used by the bulk monodromies at this :math:`\\gamma` (before ``rk4_steps``'s
    stability floor); on the grid of :func:`~flapping_formations.analysis.floquet.lag_grid` they meet the :math:`10^{-6}` promised by
    :func:`~flapping_formations.analysis.floquet.floquet_map`."""
    gamma = in_range("gamma", gamma, *GAMMA_RANGE)
    return int(max(200, min(4000, 40 * gamma)))


def rk4_steps(leader, n_steps):
    r"""RK4 steps: the default, raised where needed so that :math:`h\gamma\max D'(U_1)\le1/2` (RK4 is then stable)."""
    c_max = float(np.max(leader.model.damping(leader.U(np.linspace(0.0, 1.0, 257)))))
    need = int(np.ceil(2 * leader.gamma * c_max))
    if n_steps is None:
        return max(default_steps(leader.gamma), need)
    n = positive_int("n_steps", n_steps, minimum=8, maximum=10**6)
    if n < need:
        raise ValueError(f"n_steps must be >= {need} at gamma = {leader.gamma:g} (RK4 with h gamma max D'(U) > 1/2 "
                         f"is inaccurate or unstable); got {n_steps!r}")
    return n



# the half-step index of each RK4 stage within its step: start, midpoint (twice), end
STAGE_HALF_STEPS = (0, 1, 1, 2)


def rk4_step(f, y, h, k1=None):
    r"""One step of classical RK4 for :math:`y'=f`: :math:`y+\frac h6(k_1+2k_2+2k_3+k_4)`.

    ``y`` is anything with ``+`` and multiplication by a number: an array, a float, a complex
    number packing two real components, or ``Components`` (several arrays stepped together).
    ``f(i, y)`` gets the stage ``i`` = 0, 1, 2, 3 (at the step's start, its midpoint twice, its end:
    ``STAGE_HALF_STEPS``) and that stage's state :math:`y`, :math:`y+\frac h2k_1`,
    :math:`y+\frac h2k_2`, :math:`y+hk_3`, and returns the derivative in the same form; it reads
    whatever delayed or tabulated values the stage needs itself.  ``k1`` is ``f(0, y)`` when the
    caller has it already (it evaluated the step's start to record it).  Every fixed-step engine of
    the package steps with it.
    """
    if k1 is None:
        k1 = f(0, y)
    k2 = f(1, y + h / 2 * k1)
    k3 = f(2, y + h / 2 * k2)
    k4 = f(3, y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Components:
    """Several arrays stepped as one state by ``rk4_step``: ``+`` and multiplication by a number
    act on each (the same arithmetic as on each array alone); indexing reads and replaces one."""

    __slots__ = ("parts",)

    def __init__(self, parts):
        self.parts = list(parts)

    def __add__(self, other):
        return Components([a + b for a, b in zip(self.parts, other.parts)])

    def __rmul__(self, c):
        return Components([c * a for a in self.parts])

    def __getitem__(self, i):
        return self.parts[i]

    def __setitem__(self, i, value):
        self.parts[i] = value

    def __iter__(self):
        return iter(self.parts)

    def __len__(self):
        return len(self.parts)


def delay_stencils(r: float):
    """For a delay of r >= 1 grid steps: per RK4 stage c in (0, 1/2, 1), the 4 offsets (<= 0) and Lagrange weights."""
    out = []
    for c in (0.0, 0.5, 1.0):
        pos = c - r                       # delayed time in grid units relative to the step start
        base = min(math.floor(pos) - 1, -3)
        nodes = np.arange(base, base + 4)
        w = np.array([np.prod([(pos - nodes[m]) / (nodes[i] - nodes[m]) for m in range(4) if m != i])
                      for i in range(4)])
        out.append((nodes, w))
    return out


def delay_lookback(r: float) -> int:
    """Grid points behind the current one that the stencils read."""
    return int(-min(int(s[0][0]) for s in delay_stencils(r)))


def history_points(tau, n: int) -> int:
    r"""Rows of history, at grid times :math:`-(L-1)h,\dots,0`, that :func:`delay_march` reads for the
    delay ``tau`` (periods: a scalar, or one per member of a batch, the longest counting) with
    ``n`` steps per period: 1 (the initial state) without delay."""
    t = float(np.max(tau)) if np.ndim(tau) > 0 else float(tau)
    return delay_lookback(t * n) + 1 if t > 0 else 1


def _stencil_arrays(r):
    """:func:`delay_stencils` for an array of delays ``r`` (grid steps, each >= 1): per stage, the
    offsets and weights as arrays of shape (4,) + r.shape."""
    r = np.asarray(r, dtype=float)
    out = []
    for c in (0.0, 0.5, 1.0):
        pos = c - r
        base = np.minimum(np.floor(pos) - 1, -3)
        nodes = base[None] + np.arange(4).reshape((4,) + (1,) * r.ndim)
        w = np.stack([np.prod([(pos - nodes[m]) / (nodes[i] - nodes[m]) for m in range(4) if m != i], axis=0)
                      for i in range(4)])
        out.append((nodes.astype(int), w))
    return out


def delay_march(rhs, hist, tau, n, n_periods, delayed, record=None):
    r"""Classical RK4 on the grid :math:`t_j=j/n` for :math:`y'=f(j_{1/2}, y, y(t-\tau))`.

    ``hist`` has shape (L, p, ...): y at grid times -(L-1)h..0 (row -1 is the initial state);
    ``rhs(j, y, yd)`` gets the half-step index j (time j h/2), the state and the delayed values
    of the components ``delayed``.  ``record(step, y)`` is called after every step.  Returns the
    final ring buffer ordered oldest first, shape (L, p, ...).

    ``tau`` is a scalar, or an array of one delay per member of the batch: shape ``B`` with
    ``hist.shape == (L, p) + B + (m,)`` (every delay >= h, ``L`` enough for the longest; each member
    reads its own 4-point stencil).
    """
    h = 1.0 / n
    L = hist.shape[0]
    buf = np.array(hist, dtype=float)
    head = L - 1                          # ring index of the current grid point
    per_member = np.ndim(tau) > 0
    delayed_any = bool(np.any(np.asarray(tau) > 0))
    if per_member:
        tau = np.asarray(tau, dtype=float)
        if np.any(tau * n < 1):
            raise ValueError("every per-member delay must be >= one grid step")
        st = _stencil_arrays(tau / h)
        if -int(min(s[0].min() for s in st)) >= L:
            raise ValueError("history too short for the delay stencil")
    elif tau > 0:
        st = delay_stencils(tau / h)
        if -int(st[0][0][0]) >= L:
            raise ValueError("history too short for the delay stencil")

    def yd_at(c_idx, y_stage):
        if not delayed_any:
            return y_stage[delayed]
        nodes, w = st[c_idx]
        if per_member:
            past = buf[:, delayed]                                   # (L, B..., m)
            idx = ((head + nodes) % L)[..., None]                    # (4, B..., 1)
            return np.sum(w[..., None] * np.take_along_axis(past, idx, axis=0), axis=0)
        i0, i1, i2, i3 = (head + nodes) % L
        return (w[0] * buf[i0, delayed] + w[1] * buf[i1, delayed] + w[2] * buf[i2, delayed]
                + w[3] * buf[i3, delayed])

    y = buf[head].copy()
    ydm = None

    def f(i, ys):
        nonlocal ydm
        if i == 2 and delayed_any:         # with a delay the stencil reads only the stored past:
            yd = ydm                       # stages 2 and 3 share their delayed value
        else:
            yd = yd_at(STAGE_HALF_STEPS[i], ys)
            ydm = yd if i == 1 else ydm
        return rhs(j + STAGE_HALF_STEPS[i], ys, yd)

    for k in range(n * n_periods):
        j = 2 * k
        y = rk4_step(f, y, h)
        head = (head + 1) % L
        buf[head] = y
        if record is not None:
            record(k + 1, y)
    order = (head + 1 + np.arange(L)) % L
    return buf[order]



def delay_monodromy(gamma, F, c, lag, n_steps: int, twist):
    r"""Monodromy of :math:`\ddot y_b=\gamma(F_b[y_b-w_by_{b-1}(t-\Delta)]-c\dot y_b)` for blocks b around a loop.

    Block b reads block b - 1 (block 0 reads the last block) with weight :math:`w_b=1`, except
    :math:`w_0` = ``twist`` (the Bloch factor :math:`e^{-iq}` of a unit cell of the ring).  Classical
    RK4 with ``n_steps`` steps per period; the delayed :math:`y` is read from the stored grid by
    cubic Hermite interpolation (values :math:`y`, slopes :math:`\dot y`), so the state of the period map
    is :math:`(y,\dot y)` at the grid nodes of the last :math:`\max\Delta+2h`.

    Parameters
    ----------
    gamma : float
    F : ndarray, shape (n_blocks, 2 n_steps + 1)
        Stiffness on the half-step grid :math:`t_k=k/(2n)`.
    c : ndarray, shape (2 n_steps + 1,)
        Damping on the same grid.
    lag : ndarray, shape (2 n_steps + 1,)
        :math:`\Delta(t)`, the same for every block, > 1 step everywhere.
    n_steps : int
    twist : complex or array of shape (n_q,)

    Returns
    -------
    ndarray of complex, shape (n_q, D, D)
        D = n_blocks * 2 * (L + 1), L = history nodes before t = 0.
    """
    n = positive_int("n_steps", n_steps, minimum=8)
    F = np.atleast_2d(np.asarray(F, dtype=float))
    nb = F.shape[0]
    c = np.asarray(c, dtype=float)
    lag = np.asarray(lag, dtype=float)
    if F.shape[1] != 2 * n + 1 or c.shape != (2 * n + 1,) or lag.shape != (2 * n + 1,):
        raise ValueError(f"F, c and lag must be sampled on the half-step grid of 2 n_steps + 1 = {2 * n + 1} points; "
                         f"got shapes {F.shape}, {c.shape}, {lag.shape}")
    h = 1.0 / n
    if lag.min() <= h:
        raise ValueError(f"the wake age must exceed one step everywhere (min {lag.min():.4g} <= h = {h:.4g}); "
                         f"raise n_steps above {int(math.ceil(1 / lag.min()))}")
    w = np.atleast_1d(np.asarray(twist, dtype=complex))
    nq = w.size
    L = int(math.ceil(lag.max() * n)) + 2
    nodes = L + n + 1
    D = nb * 2 * (L + 1)
    Y = np.zeros((nodes, nq, nb, D), complex)
    V = np.zeros((nodes, nq, nb, D), complex)
    for b in range(nb):
        base = b * 2 * (L + 1)
        for i in range(L + 1):
            Y[i, :, b, base + i] = 1.0
            V[i, :, b, base + L + 1 + i] = 1.0
    weight = np.ones((nq, nb), complex)
    weight[:, 0] = w
    up = (np.arange(nb) - 1) % nb
    tg = np.arange(2 * n + 1) * (h / 2)

    def delayed(k2):
        """w_b y_{b-1}(t - lag) at half-step index k2 (reads stored nodes only)."""
        tau = tg[k2] - lag[k2]
        x = tau / h + L                     # node index coordinate
        j = int(math.floor(x))
        f = x - j
        val = hermite(Y[j][:, up], Y[j + 1][:, up], V[j][:, up], V[j + 1][:, up], h, f)
        return weight[:, :, None] * val

    for kstep in range(n):
        i = L + kstep
        k0 = 2 * kstep
        g = (delayed(k0), delayed(k0 + 1), delayed(k0 + 2))
        Fk = tuple(F[:, k][None, :, None] for k in (k0, k0 + 1, k0 + 2))
        ck = (c[k0], c[k0 + 1], c[k0 + 2])

        def f(stage, state):
            y, u = state
            m = STAGE_HALF_STEPS[stage]
            return Components([u, gamma * (Fk[m] * (y - g[m]) - ck[m] * u)])
        Y[i + 1], V[i + 1] = rk4_step(f, Components([Y[i], V[i]]), h)
    # the new window: nodes n .. n + L, laid out like the initial one
    Mo = np.empty((nq, D, D), complex)
    for b in range(nb):
        base = b * 2 * (L + 1)
        Mo[:, base:base + L + 1, :] = np.transpose(Y[n:n + L + 1, :, b, :], (1, 0, 2))
        Mo[:, base + L + 1:base + 2 * (L + 1), :] = np.transpose(V[n:n + L + 1, :, b, :], (1, 0, 2))
    return Mo



def period_rk4(accel, M, a_own, a_up, up, tau0, U0):
    r"""One period of a follower in :math:`(t_n, U_n)` behind the periodic upstream table ``up``, in plain Python numbers.

    ``accel(U, V_n, V_up, lag)`` is the model's scalar follower acceleration
    (:meth:`flapping_formations.model.equations.Model.scalar_follower`); ``up = (P, U, dU, Ubar)`` as
    Python lists on the grid k/M.  Returns node lists of the earlier time, U and dU (length M + 1).
    The state is stepped by ``rk4_step`` as one complex number :math:`t_n+iU_n` (both
    components in one operation, no array call per stage).
    """
    h = 1.0 / M
    Pl, Ul, dUl, Ub = up
    twopi = 2 * math.pi
    cos, floor = math.cos, math.floor

    # the state (t_n, U_n) as one complex number z = t_n + i U_n: the stepper's arithmetic on both in one operation
    stage_t = (0.0, h / 2, h / 2, h)
    t = 0.0

    def f(i, z):
        """The derivative of z at stage i of the step from t."""
        ts = t + stage_t[i]
        tau = z.real
        U = z.imag
        x = (tau - floor(tau)) * M
        j = int(x)
        if j >= M:
            j = M - 1
        r = x - j
        j1 = j + 1 if j + 1 < M else 0
        r2 = r * r
        r3 = r2 * r
        Uup = ((2 * r3 - 3 * r2 + 1) * Ul[j] + (r3 - 2 * r2 + r) * h * dUl[j] + (3 * r2 - 2 * r3) * Ul[j1]
               + (r3 - r2) * h * dUl[j1])
        return complex(U / Uup, accel(U, a_own * cos(twopi * ts), a_up * cos(twopi * tau), ts - tau))

    z = complex(float(tau0), float(U0))
    T, Us, dUs = [0.0] * (M + 1), [0.0] * (M + 1), [0.0] * (M + 1)
    for k in range(M):
        t = k * h
        k1 = f(0, z)
        T[k], Us[k], dUs[k] = z.real, z.imag, k1.imag
        z = rk4_step(f, z, h, k1)
    tau, U = z.real, z.imag
    T[M], Us[M] = tau, U
    t = 1.0
    dUs[M] = f(0, z).imag
    return T, Us, dUs

