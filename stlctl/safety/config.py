"""Settings of the CBF safety filter (paper Sec. IV-A, eq. cbf-opt). Defaults: the paper's Baxter column.

Declared with :func:`stlctl.settings.setting` (default, help, check), like :mod:`stlctl.learn.config`;
:mod:`stlctl.settings` applies overrides, validates and lists them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from stlctl.settings import SettingsError, at_least, between, one_of, positive, setting, validate

BACKENDS = ("clarabel", "cvxpy")
JACOBIANS = ("central", "autograd")


def _all_positive(ws: tuple[float, ...] | None) -> str | None:
    return None if ws is None or all(w > 0 for w in ws) else f"every weight must be > 0, got {ws}"


def clarabel_options(pairs: Any) -> str | None:
    """Each ``(name, value)`` must be a Clarabel setting of the right type (tried on a fresh settings
    object), so a bad one is refused at ``--set`` time rather than at the first QP, after a cycle of work."""
    import clarabel

    items = pairs.items() if isinstance(pairs, dict) else pairs
    for item in items:
        if not (isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str)):
            return f"expected (name, value) pairs, got {item!r}"
        try:
            setattr(clarabel.DefaultSettings(), item[0], item[1])
        except AttributeError:
            return f"{item[0]!r} is not a Clarabel setting"
        except (TypeError, ValueError, OverflowError) as exc:
            return f"{item[0]} = {item[1]!r}: {exc}"
    return None


@dataclass(frozen=True)
class CBFConfig:
    """``min (u - u_nom)' W (u - u_nom) + slack_penalty * sum(e)`` s.t.
    ``b_j(x') + (alpha - 1) b_j(x) >= lam * sigma_j - e_j``, ``e >= 0``, ``u`` in the box."""

    alpha: float = setting(0.8, "CBF rate alpha in [0, 1]: b(x') >= (1 - alpha) b(x) + lam sigma; paper: 0.8 "
                           "Baxter, 0.5 fire-fighting (authors' code 0.7)", between(0.0, 1.0))
    lam: float = setting(3.0, "lambda: how many model standard deviations sigma_j each row is tightened by; "
                         "paper: 3", at_least(0))
    weights: tuple[float, ...] | None = setting(None, "diagonal of W, one positive weight per control (None: all "
                                                 "ones); paper fire-fighting: 0.03 on each angular speed",
                                                       _all_positive)
    slack_penalty: float = setting(1e4, "rho: cost per unit of barrier slack; heavy, so slack is used only when "
                                   "no control in the box satisfies every row", positive)
    slack_tol: float = setting(1e-6, "a row whose slack exceeds this counts as infeasible (info['infeasible'])")
    skip_if_safe: bool = setting(True, "return the (box-clipped) nominal control without calling the solver when "
                                  "it already meets every row: then it is the exact optimum")
    polish: bool = setting(True, "when a row needs slack, solve the KKT system of the active set exactly after "
                            "the interior-point solve (kept only if it passes the KKT check): ~1e-12 "
                            "accurate u instead of ~1e-4, as the heavy slack term dominates the objective")
    n_z: int = setting(20, "dropout samples N_z for the moment-matched covariance; paper: 20",
                       at_least(2))
    calibrate: bool = setting(True, "from cycle 2 on, raise lambda per barrier row to the conformal quantile of the "
                               "previous model's normalised one-step errors (b_j(predicted) - b_j(real)) / sigma_j "
                               "on the runs its policy collected, which it had not seen (stlctl.safety.calibration); "
                               "off = the paper's lambda for every row")
    recalibrate_every: int = setting(5, "while a cycle collects its runs, every this many runs raise each row's lambda "
                                      "to the conformal quantile of *this* cycle's model on the runs its own policy "
                                      "collected so far (never lowering it); evaluation then uses the last one. "
                                      "Cycle 1 has nothing else to go on. 0 = off", at_least(0))
    calibrate_delta: float = setting(0.01, "miss rate of that quantile: lambda_j is exceeded by at most this share of "
                                      "fresh one-step errors (split conformal)",
                                            between(0.0, 1.0, open_lo=True, open_hi=True))
    ensemble: int = setting(5, "in cycles 1..ensemble_cycles the filter predicts with the mean of this many models, "
                            "each fitted to a bootstrap resample of the runs (the policy still trains through "
                            "the one model of the paper); each member's own dropout gives the covariance. "
                            "1 = off: the paper's single model", at_least(1))
    ensemble_cycles: int = setting(1, "cycles whose filter uses the ensemble; the first model is the one that "
                                   "knows least (Baxter seed 1, cycle 1: 32% success / 5% unsafe with one "
                                   "model, 66% / 0% with the mean of 5). Each such cycle fits `ensemble` more "
                                   "models", at_least(0))
    backend: str = setting("clarabel", "'clarabel': canonical matrices built once, Clarabel's own API with data "
                                  "updates (fast path); 'cvxpy': the same problem through cvxpy Parameters",
                           one_of(*BACKENDS))
    jacobian: str = setting("central", "signal Jacobian ds/dx': 'central' differences in one batched forward "
                                  "pass (float64, ~1e-10 accurate, ~7x faster on Baxter) or 'autograd' "
                                  "(torch.func.jacrev)", one_of(*JACOBIANS))
    fd_step: float = setting(1e-5, "relative step of the central differences: h_i = fd_step * max(1, |x_i|)",
                            positive)
    tol: float = setting(1e-10, "Clarabel tol_gap_abs = tol_gap_rel (both backends); tighter than Clarabel's 1e-8 "
                           "because the heavy slack penalty inflates the objective the relative gap is "
                           "measured against (1e-8 left 2e-6 errors in u; 1e-10 costs ~1 iteration)",
                        positive)
    tol_feas: float = setting(1e-8, "Clarabel tol_feas (both backends)", positive)
    max_iter: int = setting(100, "Clarabel iteration cap (both backends); a tiny QP needs about 10-15",
                           at_least(1))
    solver_options: tuple[tuple[str, Any], ...] = setting((), "extra Clarabel settings as (name, value) "
                                                         "pairs for both backends, e.g. (('verbose', True),)",
                                                         clarabel_options)

    def __post_init__(self) -> None:
        # Lists arrive from YAML and Python callers; keep the dataclass hashable and immutable.
        if self.weights is not None:
            object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if isinstance(self.solver_options, dict):
            object.__setattr__(self, "solver_options", tuple(self.solver_options.items()))
        validate(self)

    def weight_vector(self, m: int) -> tuple[float, ...]:
        """The diagonal of W for ``m`` controls (checks the length)."""
        if self.weights is None:
            return (1.0,) * m
        if len(self.weights) != m:
            raise SettingsError(f"cbf.weights: expected {m} values (one per control), got {len(self.weights)}")
        return self.weights

    def clarabel_settings(self) -> dict[str, Any]:
        """Clarabel settings shared by both backends (so their solutions agree to the tolerance)."""
        out: dict[str, Any] = {"verbose": False, "max_iter": self.max_iter, "tol_gap_abs": self.tol,
                               "tol_gap_rel": self.tol, "tol_feas": self.tol_feas}
        out.update(dict(self.solver_options))
        return out
