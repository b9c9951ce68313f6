"""Discrete-time CBF safety filter on a learned model (Liu, Nishioka, Belta, ICRA 2023, eq. cbf-opt).

At step ``t`` and real state ``x`` with nominal control ``u_nom`` (the policy's)::

    u_safe = argmin (u - u_nom)' W (u - u_nom) + rho * sum_j e_j
             s.t.  b_j(x') + (alpha - 1) b_j(x) >= lam * sigma_j - e_j,  e_j >= 0,  u in [u_low, u_high]

for every barrier row ``j`` active at the *next* step (``a_j <= t + 1 <= b_j``). The next state comes
from the deterministic model ``x' = F(x) + G(x) u``. The barriers are polynomials of degree <= 2 in
signal components ``s = h(x')`` (forward kinematics, ...), so ``h`` is linearised at the nominal
next state ``x̄' = F + G u_nom`` (the paper's "linearise the forward kinematics at each step")::

    s(u) ~ s̄ + A du,   s̄ = h(x̄'),  A = J G,  J = dh/dx'(x̄'),  du = u - u_nom

and then, in ``s``: affine rows are exact; concave quadratic rows (Q <= 0, e.g. stay inside a
ball) stay quadratic, as a second-order cone; convex quadratic rows (Q >= 0, e.g. keep out of a
ball) are replaced by their tangent at ``du = 0``, which lies below the convex function, so the
linearised row is a sound inner approximation. ``sigma_j^2 = g_j' Sigma g_j`` with
``g_j = J' grad_s b_j(s̄)`` and ``Sigma = covariance(x, u_nom)`` the model's moment-matched
covariance of ``x'``. ``b_j(x)`` is evaluated on the real state; at the first step of a row's
window (``t < a_j``, so ``b_j(x_t) >= 0`` was never required) a negative ``b_j(x_t)`` is replaced by 0
so the row still asks for ``b_j(x') >= lam sigma_j`` (the literal formula would allow ``b_j(x') < 0``).
``lam`` can differ per row (:meth:`CBFFilter.set_row_lambdas`); the learning loop sets it from a
conformal calibration of the model's errors (:mod:`stlctl.safety.calibration`).

Per step only numbers change: the program (:mod:`stlctl.safety.qp`) is built once per filter, with
inactive rows made vacuous by their values. Two exact shortcuts: when ``u_nom`` already meets
every active row it is the optimum and is returned without calling the solver (``skip_if_safe``);
when a row needs slack the solver's point is refined on its active set (:mod:`stlctl.safety.polish`).

The slacks keep the program feasible when no control in the box meets every row; any slack above
``cfg.slack_tol`` is reported (``info['infeasible']``, ``CBFFilter.n_infeasible``, a log line) and the
run's emergency stop decides what to do.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from stlctl.safety.barriers import BarrierRows, as_numpy
from stlctl.safety.config import CBFConfig
from stlctl.safety.linearize import SignalLinearizer
from stlctl.safety.polish import polish
from stlctl.safety.qp import QPResult, make_qp

log = logging.getLogger("stlctl.safety")
Dynamics = Callable[[np.ndarray], tuple]            # x (n,) -> (F (n,), G (n, m)), numpy or torch
Covariance = Callable[[np.ndarray, np.ndarray], object]  # (x (n,), u (m,)) -> Sigma (n, n)
EIG_REL = 1e-12
TIMES = ("dynamics_ms", "jacobian_ms", "covariance_ms", "assemble_ms", "solve_ms", "polish_ms")
MODIFIED_TOL = 1e-6   # |u_safe - u_nom| above this (relative to the box) counts as a modification
PRUNE_MIN_ROWS = 16   # from this many rows on (fleets of 6+), rows that cannot bind leave the program (_solve)


class FilterModel(Protocol):
    """What the filter needs of a learned model: its next-state prediction as two callables.

    ``stlctl.learn``'s ``DynamicsModel`` provides it; the filter never looks inside a model.
    ``seed`` starts the covariance's random stream (dropout masks); the covariance callable (or
    the object of a bound method) may have ``reseed(seed)`` to restart it (see :meth:`CBFFilter.reseed`).
    """

    def filter_callables(self, n_z: int = 20, seed: int = 0) -> tuple[Dynamics, Covariance]: ...


class CBFFilter:
    """``certify(x, u_nom, t) -> (u_safe, info)`` for a fixed set of barriers, robot and model."""

    def __init__(self, barriers: Sequence, robot, dynamics: Dynamics, covariance: Covariance | None,
                 cfg: CBFConfig | None = None) -> None:
        self.cfg = cfg = cfg or CBFConfig()
        self.barriers = tuple(barriers)
        self.robot, self.dynamics, self.covariance = robot, dynamics, covariance
        self.n, self.m = int(robot.n_state), int(robot.n_control)
        self.u_low, self.u_high = np.asarray(robot.u_low, float), np.asarray(robot.u_high, float)
        self.u_scale = float(max(1.0, np.max(self.u_high - self.u_low)))
        self.rows = rows = BarrierRows(barriers, robot)
        self.R, self.a_win, self.b_win, self.kind = rows.R, rows.a_win, rows.b_win, rows.kind
        # lambda per row: cfg.lam everywhere unless a calibration sets it (set_row_lambdas).
        self.lam_rows = np.full(self.R, float(cfg.lam))
        self.n_infeasible = 0
        if not self.R:
            self.lin = self.qp = None
            return
        self.lin = SignalLinearizer(robot, rows.vars, cfg.jacobian, cfg.fd_step)
        self.Q, self.q, self.c = rows.Q, rows.q, rows.c
        Lt_rows, dims = [], []
        for j, bar in enumerate(self.barriers):
            if bar.kind == "concave quadratic":
                # -Q = L L' (rank-revealing): ||L's||^2 = -s'Qs. Only the nonzero directions are kept.
                w, V = np.linalg.eigh(-self.Q[j])
                keep = w > EIG_REL * max(1.0, float(np.abs(w).max()))
                Lt_rows.append((V[:, keep] * np.sqrt(w[keep])).T)
                dims.append(int(keep.sum()))
            elif bar.kind in ("affine", "convex quadratic"):
                dims.append(0)
            else:
                raise ValueError(f"barrier {j} ({bar.label or bar.kind}): unknown kind {bar.kind!r}")
        self.is_soc = np.array([k > 0 for k in dims])
        self.Lt = np.vstack(Lt_rows) if Lt_rows else np.zeros((0, len(rows.vars)))   # (Ksoc, K)
        soc_rows = np.flatnonzero(self.is_soc)
        self.soc_of_row = np.repeat(soc_rows, [dims[j] for j in soc_rows])   # SOC row of each line of Lt
        self.w = np.asarray(cfg.weight_vector(self.m), dtype=np.float64)
        self.qp = make_qp(cfg.backend, self.w, cfg.slack_penalty, dims,
                          cfg.clarabel_settings())
        self.soc_rows, self.soc_dims = soc_rows, tuple(dims[j] for j in soc_rows)
        self._pruned: dict[int, object] = {}   # kept linear rows -> program (see _solve)

    @classmethod
    def from_model(cls, barriers: Sequence, robot, model: FilterModel, cfg: CBFConfig | None = None,
                   seed: int = 0) -> CBFFilter:
        """The filter on a learned model: ``cfg.n_z`` dropout samples for the covariance."""
        cfg = cfg or CBFConfig()
        dynamics, covariance = model.filter_callables(n_z=cfg.n_z, seed=seed)
        return cls(barriers, robot, dynamics, covariance, cfg)

    def reseed(self, seed: int) -> None:
        """Restart the covariance's random stream (dropout masks) at ``seed``.

        Without it the masks come from one stream across every run the filter certifies, so a run's
        corrections depend on the runs before it in the same process; reseeding per run makes a run a
        function of its own seed (evaluation in worker processes then gives the same numbers for any
        worker count). The hook is ``reseed`` on the covariance callable, or on the object of a bound
        method (the learned model's numpy snapshot has one); a covariance without one is taken to be
        deterministic.
        """
        cov = self.covariance
        hook = getattr(cov, "reseed", None) or getattr(getattr(cov, "__self__", None), "reseed", None)
        if callable(hook):
            hook(int(seed))

    # ------------------------------------------------------------------ helpers
    def set_row_lambdas(self, lam: np.ndarray) -> None:
        """Tighten row ``j`` by ``lam[j] * sigma_j`` instead of ``cfg.lam * sigma_j`` (a calibration)."""
        lam = np.asarray(lam, dtype=np.float64).reshape(-1)
        if lam.shape != (self.R,) or not (np.isfinite(lam).all() and (lam >= 0).all()):
            raise ValueError(f"row lambdas: expected {self.R} finite values >= 0, got {lam.tolist()}")
        self.lam_rows = lam.copy()

    def active(self, t: int) -> np.ndarray:
        """Rows that constrain ``x_{t+1}``: ``a_j <= t + 1 <= b_j``."""
        return (self.a_win <= t + 1) & (t + 1 <= self.b_win)

    def _holds(self, du: np.ndarray, a: np.ndarray, g: np.ndarray, P: np.ndarray, r: np.ndarray) -> bool:
        """Every row met at ``du`` without slack: ``a du + g >= ||P du + r||^2`` (0 for linear rows)."""
        lhs = a @ du + g
        if P.shape[0]:
            lhs = lhs - np.bincount(self.soc_of_row, (P @ du + r) ** 2, minlength=self.R)
        return bool((lhs >= 0.0).all())

    @staticmethod
    def _sigma(grad: np.ndarray, J: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
        """``sigma_j = sqrt(g_j' Sigma g_j)`` with ``g_j = J' grad_j`` (``d b_j / d x'``), per row."""
        gx = grad @ J
        return np.sqrt(np.maximum(((gx @ Sigma) * gx).sum(1), 0.0))

    def predict_rows(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """``b_j(x̂')`` and ``sigma_j`` for the model's prediction ``x̂' = F(x) + G(x) u`` of the next
        state, exactly as :meth:`certify` forms them at ``u_nom = u`` (for calibrating the margins)."""
        if self.covariance is None:
            raise ValueError("predicted spreads need the model's covariance")
        x, u = as_numpy(x), as_numpy(u)
        F, G = self.dynamics(x)
        x_hat = as_numpy(F).reshape(self.n) + as_numpy(G).reshape(self.n, self.m) @ u
        _, s_hat, J = self.lin(x, x_hat)
        b_hat, Qs = self.rows.at(s_hat)
        Sigma = as_numpy(self.covariance(x, u)).reshape(self.n, self.n)
        return b_hat, self._sigma(2.0 * Qs + self.q, J, Sigma)

    def violated(self, x: np.ndarray, t: int) -> np.ndarray:
        """Rows required at step ``t`` with ``b_j(x_t) <= 0``: the emergency stop's test
        (:meth:`BarrierRows.violated <stlctl.safety.barriers.BarrierRows.violated>`)."""
        return self.rows.violated(x, t)

    def barrier_values(self, x: np.ndarray) -> np.ndarray:
        """``b_j`` on a real state ``(n,)`` (:meth:`stlctl.safety.barriers.BarrierRows.values`)."""
        return self.rows.values(x)

    def _solve(self, lo, hi, a, g, P, r) -> QPResult:
        """The program on every row, or, with >= PRUNE_MIN_ROWS rows on Clarabel, on those that can bind.

        A linear row whose worst case over the box, ``g_j + sum_i min(a_ji lo_i, a_ji hi_i)``, is >= 0
        holds for every feasible ``du`` with ``e_j = 0``: leaving it out changes neither the feasible set
        nor the optimum. At 12 robots (66 pair rows, mostly far apart) a step keeps ~4 of 114 rows: the
        solve drops from ~20 to ~1 ms. One program per number of kept linear rows, built on first use;
        SOC rows are always kept (after the linear ones, in row order, as the full program has them).
        """
        if self.R < PRUNE_MIN_ROWS or self.cfg.backend != "clarabel":
            return self.qp.solve(lo, hi, a, g, P, r)
        lin = np.flatnonzero(~self.is_soc & (g + np.minimum(a * lo, a * hi).sum(1) < 0.0))
        rows = np.concatenate((lin, self.soc_rows))
        qp = self._pruned.get(len(lin))
        if qp is None:
            qp = self._pruned[len(lin)] = make_qp("clarabel", self.w, self.cfg.slack_penalty,
                                                  (0,) * len(lin) + self.soc_dims, self.cfg.clarabel_settings())
        res = qp.solve(lo, hi, a[rows], g[rows], P, r)
        e = np.zeros(self.R)
        e[rows] = res.e
        res.e = e
        return res

    # ------------------------------------------------------------------ the filter step
    def certify(self, x, u_nom, t: int) -> tuple[np.ndarray, dict]:
        """Safe control for state ``x (n,)``, nominal ``u_nom (m,)`` at step ``t``; see module docstring.

        ``info``: ``active (R,) bool``, ``b_x`` (b_j on the real state), ``b_pred`` (b_j at the nominal
        next state), ``sigma``, ``rhs`` (= lam sigma - (alpha - 1) b_x), ``margin`` (b_j of the
        linearised next state at ``u_safe`` minus ``rhs``; >= -slack; NaN when inactive), ``slack``,
        ``infeasible``, ``modified``, ``status``, ``iterations``, and times in ms: ``dynamics_ms``,
        ``jacobian_ms`` (signals and J), ``covariance_ms``, ``assemble_ms``, ``solve_ms``, ``polish_ms``,
        ``total_ms``. With no active row nothing is evaluated (``b_x`` etc. are NaN; see
        :meth:`barrier_values`) and the (clipped) nominal control is returned: it is then the optimum.
        """
        t_start = time.perf_counter()
        cfg, R = self.cfg, self.R
        # A nominal control outside the box is clipped first (a policy's tanh output never is; the
        # actuators would clip it anyway), so the linearisation point is a control that can be applied.
        x, u_nom = as_numpy(x), np.clip(as_numpy(u_nom), self.u_low, self.u_high)
        act = (self.a_win <= t + 1) & (t + 1 <= self.b_win)
        if not act.any():
            nan = np.full(R, np.nan)
            return u_nom, {"t": t, "active": act, "b_x": nan, "b_pred": nan, "sigma": nan, "rhs": nan,
                           "margin": nan, "slack": np.zeros(R), "infeasible": False, "modified": False,
                           "status": "no active rows", "iterations": 0, **dict.fromkeys(TIMES, 0.0),
                           "total_ms": (time.perf_counter() - t_start) * 1e3}
        t0 = time.perf_counter()
        F, G = self.dynamics(x)
        F, G = as_numpy(F).reshape(self.n), as_numpy(G).reshape(self.n, self.m)
        x_bar = F + G @ u_nom
        t1 = time.perf_counter()
        s_x, s_bar, J = self.lin(x, x_bar)
        t2 = time.perf_counter()
        Sigma = None
        if self.covariance is not None and (self.lam_rows > 0).any():
            Sigma = as_numpy(self.covariance(x, u_nom)).reshape(self.n, self.n)
        t3 = time.perf_counter()
        b_x = self.rows.at(s_x)[0]
        b_bar, Qs_bar = self.rows.at(s_bar)
        grad = 2.0 * Qs_bar + self.q                    # d b_j / d s at s̄   (R, K)
        sigma = self._sigma(grad, J, Sigma) if Sigma is not None else np.zeros(R)
        b_hist = np.where(self.a_win > t, np.maximum(b_x, 0.0), b_x)
        rhs = self.lam_rows * sigma + (1.0 - cfg.alpha) * b_hist
        A = J @ G                                       # ds/du (K, m)
        # Linear rows: b(s̄) + grad'A du >= rhs - e.
        # SOC rows:    ||L'(s̄ + A du)||^2 <= q'(s̄ + A du) + c - rhs + e.
        a = np.where(self.is_soc[:, None], self.q, grad) @ A
        g = np.where(self.is_soc, self.q @ s_bar + self.c, b_bar) - rhs
        P, r = self.Lt @ A, self.Lt @ s_bar
        a[~act], g[~act] = 0.0, 1.0                     # vacuous rows: 0 <= 1 + e
        if P.shape[0]:
            off = ~act[self.soc_of_row]
            P[off], r[off] = 0.0, 0.0
        t4 = time.perf_counter()
        polish_ms = 0.0
        if cfg.skip_if_safe and self._holds(np.zeros(self.m), a, g, P, r):
            # u_nom minimises the objective and meets every row with e = 0: it is the optimum, exactly;
            # the solver would only return it up to its tolerance.
            res = QPResult(np.zeros(self.m), np.zeros(R), "nominal safe", True, 0, 0.0)
        else:
            lo, hi = self.u_low - u_nom, self.u_high - u_nom
            res = self._solve(lo, hi, a, g, P, r)
            # Only slack-carrying solutions need it: without slack the objective is O(|du|^2) and the
            # relative gap of 1e-10 already pins u to ~1e-8.
            if res.ok and cfg.polish and (res.e > cfg.slack_tol).any():
                t5 = time.perf_counter()
                better = polish(self.w, cfg.slack_penalty, lo, hi, a, g, P, r, self.soc_of_row, res.du, res.e)
                if better is not None:
                    res.du, res.e = better
                    res.status += " polished"
                polish_ms = (time.perf_counter() - t5) * 1e3
        if res.ok:
            u_safe = np.clip(u_nom + res.du, self.u_low, self.u_high)  # the clip removes ~1e-9 IPM overshoot
            slack = np.where(act, np.maximum(res.e, 0.0), 0.0)
            margin = np.where(act, self.rows.at(s_bar + A @ (u_safe - u_nom))[0] - rhs, np.nan)
            infeasible = bool((slack > cfg.slack_tol).any())
        else:  # numerical failure: the paper's fallback (the nominal control), flagged as infeasible
            u_safe, slack, margin, infeasible = u_nom, np.zeros(R), np.full(R, np.nan), True
        modified = bool(np.abs(u_safe - u_nom).max() > MODIFIED_TOL * self.u_scale)
        self.n_infeasible += infeasible
        if infeasible:
            log.info("CBF step t=%d infeasible (%s): slack %s", t, res.status, np.round(slack, 6).tolist())
        return u_safe, {"t": t, "active": act, "b_x": b_x, "b_pred": b_bar, "sigma": sigma, "rhs": rhs,
                        "margin": margin, "slack": slack, "infeasible": infeasible, "modified": modified,
                        "status": res.status, "iterations": res.iterations, "dynamics_ms": (t1 - t0) * 1e3,
                        "jacobian_ms": (t2 - t1) * 1e3, "covariance_ms": (t3 - t2) * 1e3,
                        "assemble_ms": (t4 - t3) * 1e3, "solve_ms": res.ms, "polish_ms": polish_ms,
                        "total_ms": (time.perf_counter() - t_start) * 1e3}
