"""Per-row calibration of the filter's margins (stlctl.safety.calibration), by hand-checkable cases."""

from __future__ import annotations

import numpy as np
import pytest

from stlctl.safety.calibration import normalised_scores, row_lambdas
from tests.test_cbf import DT, WALL, iso, make, si_dynamics


def biased(dx: float):
    """The single integrator, but the model places the point ``dx`` further along x than it is."""
    def dyn(x):
        F, G = si_dynamics(x)
        return F + np.array([dx, 0.0]), G
    return dyn


def true_runs(n_runs: int = 3, steps: int = 5, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_runs):
        u = rng.uniform(-1, 1, size=(steps, 2))
        x = [np.array([0.2, 0.0])]
        for t in range(steps):
            x.append(x[-1] + DT * u[t])
        out.append((np.array(x), u))
    return out


def test_scores_are_the_model_error_of_b_over_sigma():
    # b = 1 - p.x; a model that puts the point 0.01 short of the truth is optimistic by 0.01 in b;
    # sigma of b = sqrt(1e-4) = 0.01, so every score is exactly +1 (and -1 for the pessimistic model)
    for dx, z in ((-0.01, 1.0), (0.01, -1.0)):
        filt = make(WALL, cov=iso(1e-4), dyn=biased(dx))
        scores = normalised_scores(filt, true_runs())
        assert scores.shape == (15, 1)
        np.testing.assert_allclose(scores, z, atol=1e-9)


def test_inactive_rows_and_certain_rows_give_no_score():
    filt = make("safety = G[3, 4] (p.x <= 1)", cov=iso(1e-4), dyn=biased(-0.01))
    scores = normalised_scores(filt, true_runs(1, 5))
    # the row constrains steps 3..4 only: transitions t = 2 and t = 3 lead into it
    assert np.isnan(scores[[0, 1, 4], 0]).all() and np.isfinite(scores[[2, 3], 0]).all()
    assert np.isnan(normalised_scores(make(WALL, cov=iso(0.0)), true_runs(1, 3))).all()


def test_conformal_quantile_and_floor():
    z = np.arange(1.0, 100.0)[:, None]                     # 99 scores 1..99
    assert row_lambdas(z, 0.5, 0.1)[0] == 90.0              # ceil(100 * 0.9) = 90th smallest
    assert row_lambdas(z, 95.0, 0.1)[0] == 95.0             # never below the configured lambda
    assert row_lambdas(z[:5], 0.0, 0.01)[0] == 5.0          # too few scores: the largest
    both = np.column_stack([z[:, 0], np.full(99, np.nan)])
    np.testing.assert_array_equal(row_lambdas(both, 3.0, 0.1), [90.0, 3.0])  # no score: lambda
    with pytest.raises(ValueError):
        row_lambdas(z, 3.0, 0.0)


def test_row_lambdas_tighten_the_filter():
    x, u_nom = np.array([0.9, 0.0]), np.array([1.0, 0.0])
    filt = make(WALL, cov=iso(1e-4))
    u3, _ = filt.certify(x, u_nom, 0)
    filt.set_row_lambdas([6.0])
    u6, info = filt.certify(x, u_nom, 0)
    assert u6[0] < u3[0] - 1e-3 and info["rhs"][0] == pytest.approx(6 * 0.01 + 0.2 * 0.1)
    with pytest.raises(ValueError):
        filt.set_row_lambdas([1.0, 2.0])
    with pytest.raises(ValueError):
        filt.set_row_lambdas([-1.0])
