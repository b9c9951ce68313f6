"""Cycle ``k``'s filter calibration: per-row lambdas from model ``k - 1``'s errors on fresh runs.

Model ``k - 1``'s normalised one-step barrier errors (:mod:`stlctl.safety.calibration`) on the
runs its own policy collected, which it was not trained on and which go where the next policy
will go, give each safety row's conformal lambda; they are written to
``cycles/k/calibration.json`` and read back by :func:`stlctl.loop.controller.cycle_filter`.
Cycle 1 has no such runs, and ``cbf.calibrate = false`` turns this off (the paper's lambda).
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


def finite(x: Any) -> Any:
    """NaN/inf (skipped optimiser steps, rows never active) as null, so the file is strict JSON."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    return x
