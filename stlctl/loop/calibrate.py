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
from stlctl.runs import read_json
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
    filt = cycle_filter(ctx, ctx.load_model(k - 1), k, model_cycle=k - 1)  # its lambdas play no part in the scores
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


class OwnRunScores:
    """Model ``k``'s normalised scores on cycle ``k``'s collected runs, in run order, each run scored once.

    The scores come from a filter of its own whose masks start at seed 0 and serve nothing else, so
    scoring runs ``0..n-1`` in one go (a resumed collection) or a few at a time (an unbroken one)
    draws the same masks and gives the same scores."""

    def __init__(self, ctx: RunContext, k: int) -> None:
        self.filt = cycle_filter(ctx, ctx.load_model(k), k)  # its lambdas play no part in the scores
        self.filt.reseed(0)
        self.parts: list[np.ndarray] = []
        self.runs = 0  # runs scored so far (with at least one transition)
        self.seen = 0  # runs looked at so far

    def of(self, runs: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """``z (N, R)`` over the transitions of ``runs``, a list that only grows between calls."""
        new = [r for r in runs[self.seen:] if len(r[1])]
        if new:
            self.parts.append(normalised_scores(self.filt, new))
            self.runs += len(new)
        self.seen = len(runs)
        return np.concatenate(self.parts) if self.parts else np.zeros((0, self.filt.R))


def prior_lambdas(ctx: RunContext, k: int, filt: CBFFilter) -> np.ndarray:
    """The lambdas cycle ``k`` started its collection with (the model step's, or ``cbf.lam``)."""
    p = ctx.run.cycle(k).calibration
    doc = read_json(p, "restore it from a copy (it holds the cycle's filter margins)") if p.exists() else {}
    prior = doc.get("prior_lam_rows", doc.get("lam_rows"))  # a resumed collection already raised them
    return np.asarray(prior, float) if prior is not None else np.array(filt.lam_rows, float)


def recalibrate(ctx: RunContext, k: int, filt: CBFFilter, scores: OwnRunScores,
                runs: list[tuple[np.ndarray, np.ndarray]], prior: np.ndarray) -> np.ndarray:
    """Per-row lambdas ``max(filt's lambdas now, conformal quantile of the scores on runs)``, set on
    ``filt`` and written to cycle ``k``'s ``calibration.json`` (with ``prior``, the lambdas the
    collection started from, and ``source: "collect"``). They only grow within a cycle."""
    cbf = ctx.cfg.cbf
    z = scores.of(runs)
    lam = np.maximum(np.maximum(prior, filt.lam_rows), row_lambdas(z, cbf.lam, cbf.calibrate_delta))
    filt.set_row_lambdas(lam)
    atomic_write_text(ctx.run.cycle(k).calibration, json.dumps(finite({
        "lam_rows": lam.tolist(), "prior_lam_rows": np.asarray(prior, float).tolist(),
        "rows": [b.label or b.kind for b in ctx.spec.barriers], "delta": cbf.calibrate_delta,
        "source": "collect", "runs": scores.runs, "transitions": len(z)}), indent=2))
    ctx.run.log("recalibration", cycle=k, runs=scores.runs, transitions=len(z),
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
