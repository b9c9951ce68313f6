"""The filter's convex program, built once per filter, with two interchangeable backends.

Decision variables ``z = [du (m), e (R)]`` with ``du = u - u_nom`` and one slack per barrier row::

    min  du' W du + rho * sum(e)
    s.t. lo <= du <= hi                               (lo = u_low - u_nom, hi = u_high - u_nom)
         e >= 0
         a_j' du + g_j + e_j >= ||P_j du + r_j||^2     j = 1..R

A row with ``k_j = 0`` (no ``P_j``) is linear (affine and linearised convex barriers); a row with
``k_j > 0`` is a concave quadratic barrier kept exact, a rotated second-order cone
``||x||^2 <= t  <=>  ||(2x, t - 1)|| <= t + 1`` with ``x = P_j du + r_j``, ``t = a_j' du + g_j + e_j``.
An inactive row gets ``a = 0, P = 0, r = 0, g = 1`` (``0 <= 1 + e``): vacuous, same structure.

* :class:`ClarabelQP` (fast path) writes Clarabel's canonical form ``min 1/2 z'Pz + q'z``,
  ``Az + s = b``, ``s in K`` once, with a fixed sparsity pattern (explicit zeros kept), and per step
  only overwrites the nonzeros of ``A`` and ``b`` (``DefaultSolver.update``; presolve off so updates are
  allowed). Clarabel keeps the symbolic KKT factorisation and re-applies the equilibration of the
  first data, so a step costs the interior-point iterations only.
* :class:`CvxpyQP`: the same problem as one DPP cvxpy ``Problem`` over ``Parameter`` s (the reference
  the fast path is tested against; cvxpy's wrapper costs ~1 ms a call).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp


@dataclass
class QPResult:
    du: np.ndarray
    e: np.ndarray
    status: str          # lower-case solver status, e.g. "solved"
    ok: bool             # solved or solved to reduced accuracy
    iterations: int
    ms: float            # wall time of the backend call (update + solve, or cvxpy's whole solve)


class _QPBase:
    def __init__(self, weights: Sequence[float], rho: float, soc_dims: Sequence[int], settings: dict) -> None:
        self.w = np.asarray(weights, dtype=np.float64)
        self.m, self.rho = len(self.w), float(rho)
        self.dims = tuple(int(k) for k in soc_dims)
        self.R = len(self.dims)
        self.lin = np.array([j for j, k in enumerate(self.dims) if k == 0], dtype=np.int64)
        self.soc = np.array([j for j, k in enumerate(self.dims) if k > 0], dtype=np.int64)
        self.ksoc = int(sum(self.dims))
        self.settings = dict(settings)


class ClarabelQP(_QPBase):
    """Fast path: canonical matrices built once, data updated in place each step."""

    def __init__(self, weights: Sequence[float], rho: float, soc_dims: Sequence[int], settings: dict) -> None:
        super().__init__(weights, rho, soc_dims, settings)
        m, R = self.m, self.R
        # Rows: box upper (m), box lower (m), e >= 0 (R), linear barrier rows, then one block
        # (first, k middle, last) per SOC row. The barrier rows ("variable rows", in row order) take
        # their du-coefficients from S = [-a; -2P] and their b from B = [g, g + 1, g - 1, 2r].
        src_row, src_b, e_rows, cones = [], [], [[] for _ in range(R)], []
        base = 2 * m + R
        for j in self.lin:
            e_rows[j].append(base + len(src_row))
            src_row.append(j)
            src_b.append(j)
        cones.append(clarabel.NonnegativeConeT(base + len(self.lin)))
        line = 0
        for j in self.soc:
            k = self.dims[j]
            e_rows[j] += [base + len(src_row), base + len(src_row) + k + 1]
            src_row += [j, *range(R + line, R + line + k), j]
            src_b += [R + j, *range(3 * R + line, 3 * R + line + k), 2 * R + j]
            cones.append(clarabel.SecondOrderConeT(k + 2))
            line += k
        self.src_row, self.src_b = np.array(src_row, dtype=np.int64), np.array(src_b, dtype=np.int64)
        nvar = len(src_row)
        nrow, nv = base + nvar, m + R
        # CSC by hand, every entry explicit (values that are zero at some step stay in the pattern).
        var_rows = base + np.arange(nvar)
        indices = [np.r_[i, m + i, var_rows] for i in range(m)] + [np.r_[base - R + j, e_rows[j]] for j in range(R)]
        indptr = np.r_[0, np.cumsum([len(ix) for ix in indices])]
        self.nz = np.concatenate([np.r_[1.0, -1.0, np.ones(nvar)] for _ in range(m)]
                                 + [-np.ones(1 + len(e_rows[j])) for j in range(R)])
        self.du_block = self.nz[:m * (2 + nvar)].reshape(m, 2 + nvar)[:, 2:]  # a view: written per step
        self.b = np.zeros(nrow)
        # The first data (ones on the pattern) fix Clarabel's equilibration for all later updates.
        Acsc = sp.csc_matrix((self.nz.copy(), np.concatenate(indices), indptr), shape=(nrow, nv))
        Pd = sp.csc_matrix((2.0 * self.w, np.arange(m), np.r_[np.arange(m + 1), np.full(R, m)]),
                           shape=(nv, nv))
        q = np.r_[np.zeros(m), np.full(R, self.rho)]
        st = clarabel.DefaultSettings()
        for key, value in self.settings.items():
            setattr(st, key, value)
        st.presolve_enable = False               # data updates are refused with presolve on
        self.solver = clarabel.DefaultSolver(Pd, q, Acsc, np.ones(nrow), cones, st)
        if not self.solver.is_data_update_allowed():
            raise RuntimeError("Clarabel refuses data updates with these settings")
        self.nrow, self.nv, self.base = nrow, nv, base

    def solve(self, lo: np.ndarray, hi: np.ndarray, a: np.ndarray, g: np.ndarray, P: np.ndarray,
              r: np.ndarray) -> QPResult:
        m, b = self.m, self.b
        b[:m], b[m:2 * m] = hi, -lo
        S = np.concatenate((a, 2.0 * P)) if P.shape[0] else a
        self.du_block[:] = -S[self.src_row].T
        b[self.base:] = np.concatenate((g, g + 1.0, g - 1.0, 2.0 * r))[self.src_b]
        t0 = time.perf_counter()
        self.solver.update(A=self.nz, b=b)
        sol = self.solver.solve()
        ms = (time.perf_counter() - t0) * 1e3
        z = np.asarray(sol.x)
        status = _status(sol.status)
        return QPResult(z[:m], z[m:], status, status in ("solved", "almostsolved"), int(sol.iterations), ms)


def _status(s: object) -> str:
    return str(s).split(".")[-1].lower()


class CvxpyQP(_QPBase):
    """Reference path: one DPP cvxpy problem over Parameters; values change, the problem never does."""

    def __init__(self, weights: Sequence[float], rho: float, soc_dims: Sequence[int], settings: dict) -> None:
        import cvxpy as cp  # here, not at module level: importing cvxpy costs ~1 s the fast path never pays

        super().__init__(weights, rho, soc_dims, settings)
        self.cp = cp
        m, R = self.m, self.R
        self.du, self.e = cp.Variable(m, name="du"), cp.Variable(R, name="e")
        self.lo, self.hi = cp.Parameter(m, name="lo"), cp.Parameter(m, name="hi")
        self.a, self.g = cp.Parameter((R, m), name="a"), cp.Parameter(R, name="g")
        self.P = [cp.Parameter((self.dims[j], m), name=f"P{j}") for j in self.soc]
        self.r = [cp.Parameter(self.dims[j], name=f"r{j}") for j in self.soc]
        cons = [self.du >= self.lo, self.du <= self.hi, self.e >= 0]
        if self.lin.size:
            cons.append(self.a[self.lin] @ self.du + self.g[self.lin] + self.e[self.lin] >= 0)
        for i, j in enumerate(self.soc):
            cons.append(cp.sum_squares(self.P[i] @ self.du + self.r[i])
                        <= self.a[j] @ self.du + self.g[j] + self.e[j])
        obj = cp.sum_squares(cp.multiply(np.sqrt(self.w), self.du)) + self.rho * cp.sum(self.e)
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        self.builds = 1                           # the Problem is built here and only here
        if not self.problem.is_dpp():
            raise RuntimeError("the CBF problem is not DPP: every step would re-canonicalise it")

    def solve(self, lo: np.ndarray, hi: np.ndarray, a: np.ndarray, g: np.ndarray, P: np.ndarray,
              r: np.ndarray) -> QPResult:
        self.lo.value, self.hi.value, self.a.value, self.g.value = lo, hi, a, g
        at = 0
        for i, j in enumerate(self.soc):
            k = self.dims[j]
            self.P[i].value, self.r[i].value = P[at:at + k], r[at:at + k]
            at += k
        cp = self.cp
        t0 = time.perf_counter()
        try:
            self.problem.solve(solver=cp.CLARABEL, **self.settings)
        except cp.SolverError as exc:
            ms = (time.perf_counter() - t0) * 1e3
            return QPResult(np.zeros(self.m), np.zeros(self.R), f"error: {exc}", False, 0, ms)
        ms = (time.perf_counter() - t0) * 1e3
        status = self.problem.status
        ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
        if not ok:
            return QPResult(np.zeros(self.m), np.zeros(self.R), status, False, 0, ms)
        iters = self.problem.solver_stats.num_iters or 0
        return QPResult(np.asarray(self.du.value), np.asarray(self.e.value),
                        "solved" if status == cp.OPTIMAL else "almostsolved", True, int(iters), ms)


def make_qp(backend: str, weights: Sequence[float], rho: float, soc_dims: Sequence[int],
            settings: dict) -> ClarabelQP | CvxpyQP:
    return (ClarabelQP if backend == "clarabel" else CvxpyQP)(weights, rho, soc_dims, settings)
