"""Cycle ``k``'s filter calibration: per-row lambdas from model ``k - 1``'s errors on fresh runs.

Model ``k - 1``'s normalised one-step barrier errors (:mod:`stlctl.safety.calibration`) on the
runs its own policy collected, which it was not trained on and which go where the next policy
will go, give each safety row's conformal lambda; they are written to
``cycles/k/calibration.json`` and read back by :func:`stlctl.loop.controller.cycle_filter`.
Cycle 1 has no such runs, and ``cbf.calibrate = false`` turns this off (the paper's lambda).

That calibration is one policy late: cycle ``k``'s policy goes where cycle ``k - 1``'s did not, and
cycle 1's first model has only the exploration to go on (Baxter, seed 1: lambda = 3 and 70 % of the
evaluation unsafe with the filter, the table row's one-step errors up to 7 sigma on the policy's own
runs). So while cycle ``k`` collects, every ``cbf.recalibrate_every`` runs the same conformal
quantile is taken of model ``k``'s errors on the runs policy ``k`` has collected so far
(:func:`recalibrate`), and each row's lambda is raised to it, never lowered. The rest of the
collection and the cycle's evaluation use the raised lambdas; the last cycle, which collects
nothing, keeps the model step's.
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np

from stlctl.atomic import atomic_write_text
from stlctl.loop.context import RunContext
from stlctl.loop.controller import cycle_filter
from stlctl.loop.rundata import RunData
from stlctl.safety.calibration import normalised_scores, row_lambdas
from stlctl.safety.cbf import CBFFilter


def calibrate(ctx: RunContext, k: int, data: RunData) -> None:
    """Write cycle ``k``'s ``calibration.json`` (nothing for cycle 1 or with calibration off)."""
    cbf = ctx.cfg.cbf
    if k < 2 or not cbf.calibrate:
        return
    runs = [(r.states, r.controls) for r in data.of("collect", k - 1) if len(r.controls)]
    if not runs or not ctx.spec.barriers:
        return
    filt = cycle_filter(ctx, ctx.load_model(k - 1), k)  # its lambdas play no part in the scores
    scores = normalised_scores(filt, runs)
    lam = row_lambdas(scores, cbf.lam, cbf.calibrate_delta)
    with warnings.catch_warnings():  # a row without any finite score (never active) gives NaN, as meant
        warnings.simplefilter("ignore", RuntimeWarning)
        q = np.nanquantile(scores, [0.5, 0.9, 0.99], axis=0)
    atomic_write_text(ctx.run.cycle(k).calibration, json.dumps(finite({
        "lam_rows": lam.tolist(), "rows": [b.label or b.kind for b in ctx.spec.barriers],
        "delta": cbf.calibrate_delta, "transitions": len(scores),
        "score_quantiles": {"0.5": q[0].tolist(), "0.9": q[1].tolist(), "0.99": q[2].tolist()}}), indent=2))
    ctx.run.log("calibration", cycle=k, transitions=len(scores), lam_rows=[round(float(v), 3) for v in lam])


def recalibrate(ctx: RunContext, k: int, filt: CBFFilter, runs: list[tuple[np.ndarray, np.ndarray]],
                prior: np.ndarray) -> np.ndarray:
    """Per-row lambdas ``max(filt's lambdas now, conformal quantile of filt's scores on runs)``, set on
    ``filt`` and written to cycle ``k``'s ``calibration.json`` (with ``prior``, the lambdas the
    collection started from, and ``source: "collect"``). They only grow within a cycle."""
    cbf = ctx.cfg.cbf
    filt.reseed(0)  # the masks of a fresh filter, so a resumed collection scores as an unbroken one
    scores = normalised_scores(filt, runs)
    lam = np.maximum(np.maximum(prior, filt.lam_rows), row_lambdas(scores, cbf.lam, cbf.calibrate_delta))
    filt.set_row_lambdas(lam)
    atomic_write_text(ctx.run.cycle(k).calibration, json.dumps(finite({
        "lam_rows": lam.tolist(), "prior_lam_rows": np.asarray(prior, float).tolist(),
        "rows": [b.label or b.kind for b in ctx.spec.barriers], "delta": cbf.calibrate_delta,
        "source": "collect", "runs": len(runs), "transitions": len(scores)}), indent=2))
    ctx.run.log("recalibration", cycle=k, runs=len(runs), transitions=len(scores),
                lam_rows=[round(float(v), 3) for v in lam])
    return lam


def finite(x: Any) -> Any:
    """NaN/inf (skipped optimiser steps, rows never active) as null, so the file is strict JSON."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    return x
