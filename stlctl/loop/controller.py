"""The deployed controller of a cycle: policy + learned model + CBF filter, as one object.

:class:`SafeController` is what data collection, evaluation and the public
``stlctl.Controller.load(run_dir, cycle)`` all run: ``reset()`` at the start of a run, then
``act(x)`` per step (the policy's control, certified by the filter), or ``act(x, filter=False)``
(the policy alone); ``last_info`` says what happened at the last step. Its nominal controller may
also be exploration noise (the initial data), with or without a filter.

The filter of cycle ``k`` is built by :func:`cycle_filter`: the CBF program on model ``k``'s
moment-matched dropout uncertainty, with cycle ``k``'s calibrated per-row lambdas if there are any.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from stlctl.learn.fastmodel import EnsembleNumpyModel
from stlctl.learn.policy import FastPolicy, LSTMPolicy
from stlctl.loop.ensemble import load_members
from stlctl.loop.episode import Nominal
from stlctl.runs import RunDirError, read_json
from stlctl.safety import CBFFilter

if TYPE_CHECKING:
    from stlctl.learn.model import DynamicsModel
    from stlctl.loop.context import RunContext


class PolicyNominal:
    """The fast single-step policy as a :class:`~stlctl.loop.episode.Nominal` (memory reset per run)."""

    def __init__(self, policy: LSTMPolicy) -> None:
        self.fast = FastPolicy(policy)

    def reset(self) -> None:
        self.fast.reset()

    def __call__(self, x: np.ndarray, t: int) -> np.ndarray:
        return self.fast(x)


class SafetyFilter(Protocol):
    """What the controller needs of a filter (:class:`~stlctl.safety.CBFFilter`; ``reseed`` optional)."""

    def certify(self, x: np.ndarray, u_nom: np.ndarray, t: int) -> tuple[np.ndarray, dict[str, Any]]: ...


def _reseed(obj: object, seed: int) -> None:
    hook = getattr(obj, "reseed", None)
    if callable(hook):
        hook(seed)


class SafeController:
    """``reset()``, ``act(x) -> u`` (nominal control, then the filter), ``act(x, filter=False)``,
    ``last_info``: ``t``, ``u_nom``, ``u``, ``policy_ms``, ``filtered`` and, when the filter ran,
    ``filter`` (its info plus ``correction = |u - u_nom|``)."""

    def __init__(self, nominal: Nominal, safety_filter: SafetyFilter | None = None, cycle: int | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.nominal, self.filter, self.cycle, self.clock = nominal, safety_filter, cycle, clock
        self.t = 0
        self.last_info: dict[str, Any] = {}

    @classmethod
    def for_cycle(cls, ctx: RunContext, k: int, filtered: bool = True) -> SafeController:
        """Cycle ``k``'s policy, through cycle ``k``'s filter if ``filtered``."""
        policy = ctx.load_policy(k)
        filt = cycle_filter(ctx, ctx.load_model(k), k) if filtered else None
        return cls(PolicyNominal(policy), filt, k)

    @classmethod
    def from_run(cls, run_dir: str | Path, cycle: int | None = None) -> SafeController:
        """A run directory's cycle ``cycle`` (default: the last with a model and a policy)."""
        from stlctl.loop.context import RunContext

        ctx = RunContext.open(Path(run_dir))
        return cls.for_cycle(ctx, ctx.trained_cycle(cycle))

    def reset(self, seed: int | None = None) -> None:
        """Start a new run (``t = 0``, the policy's memory cleared); ``seed`` restarts the filter's masks."""
        self.nominal.reset()
        self.t = 0
        self.last_info = {}
        if seed is not None:
            _reseed(self.filter, seed)

    def reseed(self, nominal_seed: int, filter_seed: int) -> None:
        """Restart the random streams (exploration noise, filter masks): a run then depends on these alone."""
        _reseed(self.nominal, nominal_seed)
        _reseed(self.filter, filter_seed)

    def act(self, x: np.ndarray, filter: bool = True) -> np.ndarray:  # noqa: A002 - the documented keyword
        """The control at the current step ``t``; then ``t`` advances (with or without the filter)."""
        t0 = self.clock()
        u_nom = self.nominal(x, self.t)
        info: dict[str, Any] = {"t": self.t, "u_nom": u_nom, "policy_ms": (self.clock() - t0) * 1e3,
                                "filtered": False}
        u = u_nom
        if filter and self.filter is not None:
            u, finfo = self.filter.certify(x, u_nom, self.t)
            info["filter"] = {**finfo, "correction": float(np.linalg.norm(np.asarray(u) - np.asarray(u_nom)))}
            info["filtered"] = True
        info["u"] = u
        self.last_info = info
        self.t += 1
        return u


def cycle_filter(ctx: RunContext, model: DynamicsModel, k: int, model_cycle: int | None = None) -> CBFFilter:
    """The CBF filter on ``model`` with moment-matched uncertainty; from cycle 2 on, each row's
    lambda comes from ``cycles/k/calibration.json`` (:mod:`stlctl.loop.calibrate`).

    When cycle ``k`` has an ensemble (``cycles/k/ensemble.json``, :mod:`stlctl.loop.ensemble`) and
    ``model`` is cycle ``k``'s own (``model_cycle`` None or ``k``), the filter predicts with the
    ensemble's mean instead. The calibration of cycle ``k`` scores model ``k - 1`` alone
    (``model_cycle = k - 1``), as it always has."""
    members = load_members(ctx, k) if model_cycle is None or model_cycle == k else None
    if members is None:
        filt = CBFFilter.from_model(ctx.spec.barriers, ctx.robot, model, ctx.cfg.cbf)
    else:  # the first cycles: the mean of the cycle's ensemble (stlctl.loop.ensemble)
        snap = EnsembleNumpyModel(members, n_z=ctx.cfg.cbf.n_z)
        filt = CBFFilter(ctx.spec.barriers, ctx.robot, snap.dynamics, snap.covariance, ctx.cfg.cbf)
    lam = calibrated_lambdas(ctx, k)
    if lam is not None:
        filt.set_row_lambdas(lam)
    return filt


def calibrated_lambdas(ctx: RunContext, k: int) -> np.ndarray | None:
    """Per-row lambda of cycle ``k``'s filter, or None (calibration off, or cycle 1)."""
    p = ctx.run.cycle(k).calibration
    if not ctx.cfg.cbf.calibrate:
        return None
    if not p.exists():
        if _calibration_written(ctx, k):  # else the filter would silently not be the one the run evaluated
            raise RunDirError(f"{p} is missing; restore it from a copy (it holds the margins of cycle {k}'s "
                              "safety filter)")
        return None
    doc = read_json(p, "restore it from a copy (it holds the margins of the cycle's safety filter)")
    lam = doc.get("lam_rows") if isinstance(doc, dict) else "?"  # runs before format 2 stored a state scale
    if lam is None:
        return None
    try:
        return np.asarray(lam, dtype=np.float64).reshape(len(ctx.spec.barriers))
    except (TypeError, ValueError):
        raise RunDirError(f"{p}: lam_rows is not one number per safety row ({len(ctx.spec.barriers)})") from None


def _calibration_written(ctx: RunContext, k: int) -> bool:
    """Whether cycle ``k``'s model step wrote ``calibration.json`` (see :func:`stlctl.loop.calibrate.calibrate`):
    from cycle 2 on, once the step is done, when the spec has safety rows and cycle ``k - 1`` collected runs."""
    if k < 2 or not ctx.spec.barriers or f"model:{k}" not in ctx.run.state()["done"]:
        return False
    from stlctl.loop.rundata import RunData

    return any(len(r.controls) for r in RunData.read(ctx.run).of("collect", k - 1))
