"""Calibrating the filter's margins per barrier row on data the model has not seen.

The filter tightens row ``j`` by ``lam * sigma_j``, with ``sigma_j`` the dropout spread of
``b_j(x')``. Dropout spread is a poor guide to the model's error on states its data never covered,
and a new policy goes exactly there (Baxter, seed 1, cycle 1: one-step errors of the table row up to
5 sigma, the filter feasible at every step and 58 % of the runs unsafe). So the spread is rescaled
by what the model's errors were on fresh runs, in the quantity the filter constrains. For each
transition ``(x, u, x')`` the *normalised score* of row ``j`` is::

    z_j = (b_j(x̂') - b_j(x')) / sigma_j(x, u),      x̂' = F(x) + G(x) u  (the model's prediction)

positive when the model is optimistic about the row. The calibrated multiplier is its conformal
``(1 - delta)`` quantile, never below the configured ``lam``::

    lam_j = max(lam, z_j[ceil((N + 1)(1 - delta))])     (the k-th smallest of the N scores)

(split conformal prediction with ``sigma_j`` as the difficulty: on exchangeable data the next
score exceeds ``lam_j`` with probability at most ``delta``). Only rows active at the transition's
next step count. The loop scores model ``k - 1`` on the runs its own policy collected (which it was
not trained on) and hands ``lam_j`` to cycle ``k``'s filter; see
:mod:`stlctl.loop.calibrate`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from stlctl.safety.cbf import CBFFilter

SIGMA_FLOOR = 1e-9  # a row the model is certain about (sigma ~ 0) gives no score


def normalised_scores(filt: CBFFilter, runs: Iterable[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``z (N, R)`` over every transition of ``runs`` (``states (L+1, n)``, ``controls (L, m)``);
    NaN where a row is inactive at the next step or its ``sigma`` is below ``SIGMA_FLOOR``."""
    rows = []
    for states, controls in runs:
        for t in range(len(controls)):
            b_hat, sigma = filt.predict_rows(states[t], controls[t])
            z = (b_hat - filt.barrier_values(states[t + 1])) / np.maximum(sigma, SIGMA_FLOOR)
            z[~filt.active(t) | (sigma < SIGMA_FLOOR)] = np.nan
            rows.append(z)
    return np.array(rows).reshape(-1, filt.R)


def row_lambdas(scores: np.ndarray, lam: float, delta: float) -> np.ndarray:
    """``lam_j = max(lam, conformal (1 - delta) quantile of the finite scores of row j)``.

    A row with too few scores for that quantile (``ceil((N + 1)(1 - delta)) > N``) takes its largest
    score; a row without any keeps ``lam``."""
    if not 0.0 < delta < 1.0:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    out = np.full(scores.shape[1], float(lam))
    for j in range(scores.shape[1]):
        z = np.sort(scores[:, j][np.isfinite(scores[:, j])])
        if z.size:
            k = min(math.ceil((z.size + 1) * (1.0 - delta)), z.size)
            out[j] = max(float(lam), float(z[k - 1]))
    return out
