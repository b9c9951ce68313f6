"""Settings of the CBF safety filter (paper Sec. IV-A, eq. cbf-opt). Defaults: the paper's Baxter column.

Every field carries a one-line ``help`` in its metadata (``dataclasses.fields(CBFConfig)``), in the
same style as :mod:`stlctl.learn.config`, so the CLI can print them and a descriptor's ``train:``
section can override them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

BACKENDS = ("clarabel", "cvxpy")
JACOBIANS = ("central", "autograd")


def _f(default: Any, help: str) -> Any:  # noqa: A002 - "help" is the natural key for --help text
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class CBFConfig:
    """``min (u - u_nom)' W (u - u_nom) + slack_penalty * sum(e)`` s.t.
    ``b_j(x') + (alpha - 1) b_j(x) >= lam * sigma_j - e_j``, ``e >= 0``, ``u`` in the box."""

    alpha: float = _f(0.8, "CBF rate alpha in [0, 1]: b(x') >= (1 - alpha) b(x) + lam sigma; paper: 0.8 "
                           "Baxter, 0.5 fire-fighting (authors' code 0.7)")
    lam: float = _f(3.0, "lambda: how many model standard deviations sigma_j each row is tightened by; "
                         "paper: 3")
    weights: tuple[float, ...] | None = _f(None, "diagonal of W, one positive weight per control (None: all "
                                                 "ones); paper fire-fighting: 0.03 on each angular speed")
    slack_penalty: float = _f(1e4, "rho: cost per unit of barrier slack; heavy, so slack is used only when "
                                   "no control in the box satisfies every row")
    slack_tol: float = _f(1e-6, "a row whose slack exceeds this counts as infeasible (info['infeasible'])")
    skip_if_safe: bool = _f(True, "return the (box-clipped) nominal control without calling the solver when "
                                  "it already meets every row: then it is the exact optimum")
    polish: bool = _f(True, "when a row needs slack, solve the KKT system of the active set exactly after "
                            "the interior-point solve (kept only if it passes the KKT check): ~1e-12 "
                            "accurate u instead of ~1e-4, as the heavy slack term dominates the objective")
    n_z: int = _f(20, "dropout samples N_z for the moment-matched covariance (model_callables); paper: 20")
    calibrate: bool = _f(True, "from cycle 2 on, raise lambda per barrier row to the conformal quantile of the "
                               "previous model's normalised one-step errors (b_j(predicted) - b_j(real)) / sigma_j "
                               "on the runs its policy collected, which it had not seen (stlctl.safety.calibration); "
                               "off = the paper's lambda for every row")
    calibrate_delta: float = _f(0.01, "miss rate of that quantile: lambda_j is exceeded by at most this share of "
                                      "fresh one-step errors (split conformal)")
    backend: str = _f("clarabel", "'clarabel': canonical matrices built once, Clarabel's own API with data "
                                  "updates (fast path); 'cvxpy': the same problem through cvxpy Parameters")
    jacobian: str = _f("central", "signal Jacobian ds/dx': 'central' differences in one batched forward "
                                  "pass (float64, ~1e-10 accurate, ~7x faster on Baxter) or 'autograd' "
                                  "(torch.func.jacrev)")
    fd_step: float = _f(1e-5, "relative step of the central differences: h_i = fd_step * max(1, |x_i|)")
    tol: float = _f(1e-10, "Clarabel tol_gap_abs = tol_gap_rel (both backends); tighter than Clarabel's 1e-8 "
                           "because the heavy slack penalty inflates the objective the relative gap is "
                           "measured against (1e-8 left 2e-6 errors in u; 1e-10 costs ~1 iteration)")
    tol_feas: float = _f(1e-8, "Clarabel tol_feas (both backends)")
    max_iter: int = _f(100, "Clarabel iteration cap (both backends); a tiny QP needs about 10-15")
    solver_options: tuple[tuple[str, Any], ...] = _f((), "extra Clarabel settings as (name, value) "
                                                         "pairs for both backends, e.g. (('verbose', True),)")

    def __post_init__(self) -> None:
        # Lists arrive from YAML / the CLI; keep the dataclass hashable and immutable.
        if self.weights is not None:
            object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
            if any(not w > 0 for w in self.weights):
                raise ValueError(f"weights: every weight must be > 0, got {self.weights}")
        if isinstance(self.solver_options, dict):
            object.__setattr__(self, "solver_options", tuple(self.solver_options.items()))
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha: must be in [0, 1], got {self.alpha}")
        if not 0.0 < self.calibrate_delta < 1.0:
            raise ValueError(f"calibrate_delta: must be in (0, 1), got {self.calibrate_delta}")
        if self.lam < 0:
            raise ValueError(f"lam: must be >= 0, got {self.lam}")
        if not self.slack_penalty > 0:
            raise ValueError(f"slack_penalty: must be > 0, got {self.slack_penalty}")
        if self.n_z < 2:
            raise ValueError(f"n_z: a covariance needs at least 2 samples, got {self.n_z}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.jacobian not in JACOBIANS:
            raise ValueError(f"jacobian: expected one of {', '.join(JACOBIANS)}, got {self.jacobian!r}")
        if not (self.fd_step > 0 and self.tol > 0 and self.tol_feas > 0 and self.max_iter > 0):
            raise ValueError("fd_step, tol, tol_feas and max_iter must be > 0")

    def weight_vector(self, m: int) -> tuple[float, ...]:
        """The diagonal of W for ``m`` controls (checks the length)."""
        if self.weights is None:
            return (1.0,) * m
        if len(self.weights) != m:
            raise ValueError(f"weights: expected {m} values (one per control), got {len(self.weights)}")
        return self.weights

    def clarabel_settings(self) -> dict[str, Any]:
        """Clarabel settings shared by both backends (so their solutions agree to the tolerance)."""
        out: dict[str, Any] = {"verbose": False, "max_iter": self.max_iter, "tol_gap_abs": self.tol,
                               "tol_gap_rel": self.tol, "tol_feas": self.tol_feas}
        out.update(dict(self.solver_options))
        return out


def cbf_help() -> dict[str, str]:
    """``{field: help (default ...)}`` in declaration order, for ``--help`` text."""
    return {f.name: f"{f.metadata['help']} (default {f.default!r})" for f in dataclasses.fields(CBFConfig)}
