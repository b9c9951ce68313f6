"""Active-set polishing of the interior-point solution (as OSQP's ``polish``, for the filter's program).

An interior-point solver stops at a relative duality gap. In the filter's program the slack term
``rho * sum(e)`` (rho ~ 1e4) dominates the objective whenever a row needs slack, so a relative
gap of 1e-10 still leaves ~1e-5 errors in ``u`` along lightly weighted controls (W = 0.03). Given
the solver's point, we guess the active set and solve the KKT conditions of that set exactly:

* box: ``du_i`` at ``lo_i`` or ``hi_i`` -> fixed there;
* rows ``c_j(du) = a_j'du + g_j - ||P_j du + r_j||^2 >= -e_j``: *slack* rows (``e_j > 0``) carry the
  multiplier ``rho`` exactly, *tight* rows (``c_j = 0, e_j = 0``) an unknown ``mu_j in [0, rho]``,
  the others none.

Stationarity on the free coordinates ``f`` and the tight rows' equalities::

    2 W_f du_f - sum_tight mu_j grad c_j - rho sum_slack grad c_j = 0,   c_j(du) = 0  (j tight)

is linear when all involved rows are linear (one solve) and solved by Newton otherwise (the SOC
rows' ``c_j`` are concave quadratics). The result is accepted only if it passes the full KKT check
(primal feasibility, multiplier signs, box multipliers) and does not raise the objective; otherwise
the solver's point is kept.
"""

from __future__ import annotations

import numpy as np


def polish(w: np.ndarray, rho: float, lo: np.ndarray, hi: np.ndarray, a: np.ndarray, g: np.ndarray,
           P: np.ndarray, r: np.ndarray, soc_of_row: np.ndarray, du0: np.ndarray, e0: np.ndarray,
           tol: float = 1e-6, newton_iters: int = 8) -> tuple[np.ndarray, np.ndarray] | None:
    """Polished ``(du, e)``, or ``None`` when the guessed active set fails the KKT check."""
    R, m = a.shape
    has_soc = np.bincount(soc_of_row, minlength=R) > 0 if P.shape[0] else np.zeros(R, bool)

    def c_and_grad(du: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, grad = a @ du + g, a.copy()
        if P.shape[0]:
            y = P @ du + r
            c -= np.bincount(soc_of_row, y * y, minlength=R)
            np.add.at(grad, soc_of_row, -2.0 * y[:, None] * P)
        return c, grad

    scale = np.maximum(1.0, hi - lo)
    at_hi, at_lo = du0 >= hi - tol * scale, du0 <= lo + tol * scale
    fixed = at_hi | at_lo
    free = ~fixed
    c0, _ = c_and_grad(du0)
    slack = e0 > tol * max(1.0, float(np.abs(g).max()))
    tight = ~slack & (np.abs(c0) <= tol * (1.0 + np.abs(g)))
    du = np.where(at_hi, hi, np.where(at_lo, lo, du0))
    T, nf = np.flatnonzero(tight), int(free.sum())
    if len(T) > nf:
        return None
    HP = [2.0 * P[soc_of_row == j].T @ P[soc_of_row == j] if has_soc[j] else None for j in range(R)]
    mu = np.zeros(len(T))
    for it in range(newton_iters):
        c, grad = c_and_grad(du)
        res1 = 2.0 * w * du - grad[T].T @ mu - rho * grad[slack].sum(0)
        res = np.r_[res1[free], c[T]]
        if not res.size or (it and np.abs(res).max() < 1e-13 * (1.0 + rho)):
            break
        H = np.diag(2.0 * w)
        for j in np.flatnonzero(has_soc & (slack | tight)):
            H += (rho if slack[j] else mu[np.searchsorted(T, j)]) * HP[j]
        Gt = grad[T][:, free]
        K = np.block([[H[np.ix_(free, free)], -Gt.T], [Gt, np.zeros((len(T), len(T)))]])
        try:
            step = np.linalg.solve(K, -res)
        except np.linalg.LinAlgError:
            return None
        du[free] += step[:nf]
        mu += step[nf:]
    c, grad = c_and_grad(du)
    lag = 2.0 * w * du - grad[T].T @ mu - rho * grad[slack].sum(0)
    gscale = 1e-7 * (1.0 + rho * float(np.abs(grad).max()))
    ok = (np.all(du <= hi + 1e-12 * scale) and np.all(du >= lo - 1e-12 * scale)     # box
          and np.all(mu >= -1e-9 * rho) and np.all(mu <= rho * (1 + 1e-9))          # 0 <= mu <= rho
          and np.all(c[~slack] >= -1e-10 * (1.0 + np.abs(g[~slack])))               # rows met
          and np.all(c[slack] < 0)                                                  # slack needed
          and np.all(np.abs(lag[free]) <= gscale)                                   # stationarity
          and np.all(lag[at_hi] <= gscale) and np.all(lag[at_lo] >= -gscale))       # box multipliers
    if not ok:
        return None
    e = np.where(slack, np.maximum(-c, 0.0), 0.0)
    obj = lambda d, s: float(w @ (d * d) + rho * s.sum())  # noqa: E731
    if obj(du, e) > obj(du0, np.maximum(e0, 0.0)) + 1e-9 * (1.0 + abs(obj(du0, e0))):
        return None
    return du, e
