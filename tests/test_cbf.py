"""The CBF safety filter (stlctl.safety): exact small systems with known dynamics.

Most tests use a planar single integrator ``p' = p + dt u`` (relative degree 1, so every statement
about the next state is exact), one uses the point-mass robot's double integrator, and the
backend-equivalence test uses a nonlinear output map so the linearisation is exercised.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from stlctl.robots.descriptor import RobotSpec, SignalDef, load_robot
from stlctl.safety import BarrierRows, CBFConfig, CBFFilter
from stlctl.safety.linearize import SignalLinearizer
from stlctl.spec import parse_spec

torch.set_num_threads(1)
DT = 0.1


def _robot(n: int, m: int, signals: dict[str, tuple[int, object]], u_max: float = 1.0) -> RobotSpec:
    return RobotSpec(name="test", path=Path("test.yaml"), system="none", dt=DT, substeps=1,
                     state_names=tuple(f"x{i}" for i in range(n)),
                     control_names=tuple(f"u{i}" for i in range(m)),
                     u_low=(-u_max,) * m, u_high=(u_max,) * m, init={},
                     signals={k: SignalDef(k, d, fn) for k, (d, fn) in signals.items()})


SI = _robot(2, 2, {"p": (2, lambda X: X[..., 0:2])})


def si_dynamics(x):
    return np.asarray(x, float).copy(), DT * np.eye(2)


def iso(s2: float):
    return lambda x, u: s2 * np.eye(len(x))


def barriers(text: str, signals: dict[str, int] | None = None):
    return parse_spec(text, "test.stl", signals=signals or {"p": 2}).barriers


def make(text: str, cov=iso(0.0), robot=SI, dyn=si_dynamics, signals=None, **cfg) -> CBFFilter:
    return CBFFilter(barriers(text, signals), robot, dyn, cov, CBFConfig(**cfg))


WALL = "safety = G[0, 50] (p.x <= 1)"


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_affine_wall_modifies_unsafe_and_keeps_safe(backend):
    sigma0 = 0.01
    f = make(WALL, cov=iso(sigma0 ** 2), backend=backend)
    x = np.array([0.95, 0.0])
    u, info = f.certify(x, np.array([1.0, 0.3]), t=0)
    # b = 1 - p.x: b(x') >= (1 - alpha) b(x) + lam sigma = 0.2 * 0.05 + 3 * 0.01 -> p.x' <= 0.96 -> u_x <= 0.1
    assert u == pytest.approx([0.1, 0.3], abs=1e-6)
    assert info["sigma"][0] == pytest.approx(sigma0, rel=1e-6) and info["modified"] and not info["infeasible"]
    b_next = 1.0 - (x[0] + DT * u[0])
    assert b_next + (0.8 - 1.0) * 0.05 >= 3 * sigma0 - 1e-7
    assert info["margin"][0] == pytest.approx(0.0, abs=1e-6)
    safe = np.array([-0.5, 0.2])
    u2, info2 = f.certify(x, safe, t=0)
    assert u2 == pytest.approx(safe, abs=1e-7) and not info2["modified"]
    for key in ("solve_ms", "total_ms", "jacobian_ms", "status", "slack", "active"):
        assert key in info2


def test_ball_avoidance_closed_loop():
    f = make("region obs = ball([0, 0], 0.5)\nsafety = G[0, 80] (p not in obs)", cov=iso(0.005 ** 2))
    assert f.kind == ("convex quadratic",)
    rng = np.random.default_rng(1)
    p, goal, modified, closest = np.array([-2.0, 0.0]), np.array([2.0, 0.2]), 0, np.inf
    for t in range(80):
        d = goal - p                                    # the straight line start -> goal crosses the ball
        u_nom = d / max(np.linalg.norm(d), 1e-9)
        u, info = f.certify(p, u_nom, t)
        modified += info["modified"]
        # the true system: 5 % more control gain than the model and a small disturbance
        p = p + 1.05 * DT * u + rng.normal(0, 0.001, 2)
        closest = min(closest, np.linalg.norm(p))
        assert np.linalg.norm(p) > 0.5, f"entered the ball at t={t + 1}: {p}"
    assert modified > 5 and closest < 0.55 and p[0] > 1.0     # steered along the ball and got past


def test_concave_ball_kept_exact_matches_grid_search():
    w = (1.0, 0.3)
    f = make("safety = G[0, 50] (norm(p) <= 1)", cov=iso(0.01 ** 2), weights=w)
    assert f.kind == ("concave quadratic",) and f.qp.ksoc == 2
    x, u_nom = np.array([0.6, 0.7]), np.array([1.0, 0.6])
    u, info = f.certify(x, u_nom, t=0)
    rhs = info["rhs"][0]

    def lhs(u):  # b(x') with the exact next state (single integrator: the linearisation is exact)
        pn = x + DT * u
        return 1.0 - (pn ** 2).sum(-1)

    # the quadratic row is met with equality: a tangent (linearised) row would overshoot b(x')
    assert lhs(u) == pytest.approx(rhs, abs=1e-7)
    g = np.linspace(-1, 1, 2001)
    U = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    feas = U[lhs(U) >= rhs]
    cost = ((feas - u_nom) ** 2 * w).sum(-1)
    best = cost.min()
    qp_cost = float(((u - u_nom) ** 2 * w).sum())
    assert qp_cost <= best + 1e-9           # no feasible grid point beats the QP optimum
    assert qp_cost >= best - 2e-3           # and the grid optimum is within its resolution
    assert np.abs(feas[cost.argmin()] - u).max() < 5e-3


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_infeasible_uses_slack_and_stays_in_box(backend):
    pm = load_robot("point_mass")
    dt = pm.dt

    def dyn(x):  # exact zero-order hold of the double integrator
        A = np.eye(4)
        A[0, 2] = A[1, 3] = dt
        B = np.zeros((4, 2))
        B[0, 0] = B[1, 1] = 0.5 * dt ** 2
        B[2, 0] = B[3, 1] = dt
        return A @ x, B

    f = CBFFilter(barriers("safety = G[0, 20] (p.x <= 1)"), pm, dyn, iso(1e-6), CBFConfig(backend=backend))
    x = np.array([0.9, 0.0, 2.0, 0.0])          # 2 m/s at 10 cm from the wall: no braking suffices
    u, info = f.certify(x, np.array([0.5, 0.7]), t=3)
    assert info["infeasible"] and info["slack"][0] > 0.1
    assert np.all(u >= pm.u_low) and np.all(u <= pm.u_high)
    assert u[0] == pytest.approx(-1.0, abs=1e-6)     # least slack: brake as hard as the box allows
    assert u[1] == pytest.approx(0.7, abs=1e-6)      # the free axis keeps its nominal value
    assert f.n_infeasible == 1


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
def test_inactive_rows_leave_control_unchanged(backend):
    text = "safety = G[5, 8] (p.x <= 1) and G[0, 50] (p.y <= 1)"
    f = make(text, backend=backend)
    x, u_nom = np.array([0.99, 0.0]), np.array([1.0, 0.5])     # would break p.x <= 1, not p.y <= 1
    for t in (0, 3, 8, 20):                                    # t + 1 outside [5, 8]
        u, info = f.certify(x, u_nom, t)
        assert u == pytest.approx(u_nom, abs=1e-7), t
        assert not info["active"][0] and info["active"][1] == (t + 1 <= 50)
    u, info = f.certify(x, u_nom, 4)                           # t + 1 = 5: now active
    assert info["active"].all() and u[0] < 0.2 and u[1] == pytest.approx(0.5, abs=1e-6)
    u, info = f.certify(x, np.array([2.0, -3.0]), 60)          # nothing active: projection on the box
    assert u == pytest.approx([1.0, -1.0]) and info["status"] == "no active rows"


def test_first_step_of_a_window_asks_for_a_safe_next_state():
    f = make("safety = G[5, 8] (p.x <= 1)")
    x = np.array([1.05, 0.0])                  # b(x_4) = -0.05 < 0 is allowed: x_4 is outside [5, 8]
    u, info = f.certify(x, np.array([0.0, 0.0]), 4)
    # b(x_5) >= 0 is required, not b(x_5) >= (1 - alpha) b(x_4) = -0.01 (the literal formula)
    assert info["rhs"][0] == pytest.approx(0.0) and u[0] == pytest.approx(-0.5, abs=1e-6)
    u, info = f.certify(x, np.array([0.0, 0.0]), 5)   # inside the window the CBF rate applies as written
    assert info["rhs"][0] == pytest.approx(-0.2 * 0.05) and u[0] == pytest.approx(-0.4, abs=1e-6)
    assert f.barrier_values(x) == pytest.approx([-0.05])
    assert not f.violated(x, 4)[0] and f.violated(x, 5)[0]      # the emergency stop's test


def test_larger_covariance_is_more_conservative():
    x, u_nom = np.array([0.9, 0.0]), np.array([1.0, 0.0])
    ux = []
    for s2 in (0.0, 1e-5, 1e-4, 1e-3):
        u, info = make(WALL, cov=iso(s2)).certify(x, u_nom, 0)
        ux.append(u[0])
    assert all(a > b + 1e-4 for a, b in zip(ux, ux[1:], strict=False)), ux


# ---------------------------------------------------------------- nonlinear map, both backends
def _nl_signals():
    def p(X):  # a tool point on an arm: nonlinear in the angle state
        return torch.stack((X[..., 0] + 0.3 * torch.cos(X[..., 2]),
                            X[..., 1] + 0.3 * torch.sin(X[..., 2])), -1)

    def q(X):
        return (X[..., 3] * torch.tanh(X[..., 0])).unsqueeze(-1)

    return {"p": (2, p), "q": (1, q)}


NL = _robot(4, 3, _nl_signals(), u_max=1.5)
NL_SPEC = """
region obs = ball([0.5, 0.2], 0.4)
safety = G[0, 30] (p.x <= 1.5) and G[0, 30] (p not in obs) and G[2, 9] (norm(p - [0.3, 0]) <= 1.6)
     and G[3, 7] (q >= -0.5) and G[0, 12] (p.y + q <= 1.2)
"""


def nl_dynamics(x):
    x = np.asarray(x, float)
    F = x + DT * np.array([np.sin(x[2]), np.cos(x[2]), 0.1 * x[3], -0.2 * x[0]])
    G = DT * np.array([[1.0, 0.2 * np.cos(x[2]), 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0], [0.3, 0.0, 1.0]])
    return F, G


def test_fast_path_equals_cvxpy():
    rng = np.random.default_rng(7)
    bars = barriers(NL_SPEC, {"p": 2, "q": 1})
    assert {b.kind for b in bars} == {"affine", "convex quadratic", "concave quadratic"}
    scale = {"s2": 1e-4}
    cov = lambda x, u: scale["s2"] * np.diag([1.0, 2.0, 0.5, 1.0])  # noqa: E731
    kw = {"weights": (1.0, 0.5, 0.03), "alpha": 0.6}
    # Both solve every step (no pre-check), so the solvers are compared on safe nominal controls too.
    fast = CBFFilter(bars, NL, nl_dynamics, cov, CBFConfig(backend="clarabel", skip_if_safe=False, **kw))
    ref = CBFFilter(bars, NL, nl_dynamics, cov, CBFConfig(backend="cvxpy", skip_if_safe=False, **kw))
    shipped = CBFFilter(bars, NL, nl_dynamics, cov, CBFConfig(**kw))   # with the pre-check
    seen = {"modified": 0, "unchanged": 0, "partly inactive": 0, "infeasible": 0}
    for _ in range(150):
        x = rng.uniform([-0.5, -0.5, -np.pi, -1.0], [1.3, 1.0, np.pi, 1.0])
        u_nom = rng.uniform(-1.5, 1.5, 3)
        t = int(rng.integers(0, 14))
        scale["s2"] = float(10 ** rng.uniform(-6, -1))
        u1, i1 = fast.certify(x, u_nom, t)
        u2, i2 = ref.certify(x, u_nom, t)
        assert i1["status"] in ("solved", "solved polished", "no active rows"), i1["status"]
        np.testing.assert_allclose(u1, u2, atol=1e-5, err_msg=f"x={x} u={u_nom} t={t}")
        np.testing.assert_allclose(i1["slack"], i2["slack"], atol=1e-5 * max(1.0, i2["slack"].max()))
        assert i1["infeasible"] == i2["infeasible"]
        np.testing.assert_allclose(shipped.certify(x, u_nom, t)[0], u1, atol=1e-6)
        seen["modified" if i1["modified"] else "unchanged"] += 1
        seen["partly inactive"] += bool(i1["active"].any() and not i1["active"].all())
        seen["infeasible"] += i1["infeasible"]
    assert min(seen.values()) >= 5, seen


def test_rows_are_the_barriers_of_the_spec():
    text = NL_SPEC + "     and G[0, 30] ((q + p.x)^2 <= 2)\n"       # a rank-1 concave row
    bars = barriers(text, {"p": 2, "q": 1})
    f = CBFFilter(bars, NL, nl_dynamics, iso(1e-3), CBFConfig())
    assert f.qp.ksoc == 2 + 1                                       # full-rank ball + rank-1 row
    rng = np.random.default_rng(5)
    ref = CBFFilter(bars, NL, nl_dynamics, iso(1e-3), CBFConfig(backend="cvxpy", skip_if_safe=False))
    for _ in range(30):
        x = rng.uniform([-0.5, -0.5, -np.pi, -1.0], [1.3, 1.0, np.pi, 1.0])
        sig = {name: d.fn(torch.as_tensor(x)) for name, d in NL.signals.items()}
        want = np.array([float(b.value(sig)) for b in bars])
        np.testing.assert_allclose(f.barrier_values(x), want, atol=1e-12)
        u_nom = rng.uniform(-1.5, 1.5, 3)
        u1, info = f.certify(x, u_nom, 3)
        np.testing.assert_allclose(info["b_x"], want, atol=1e-12)
        np.testing.assert_allclose(u1, ref.certify(x, u_nom, 3)[0], atol=1e-5)


def test_emergency_stop_is_any_required_row_at_or_below_zero():
    """BarrierRows.stops (the runs' emergency stop) against the spec's own Barrier.value."""
    bars = barriers(NL_SPEC, {"p": 2, "q": 1})
    rows = BarrierRows(bars, NL)
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(200):
        x, t = rng.uniform([-0.5, -0.5, -1.0, -1.0], [1.6, 1.3, 1.0, 1.0]), int(rng.integers(0, 35))
        sig = {name: d.fn(torch.as_tensor(x)[None]) for name, d in NL.signals.items()}
        want = any(b.a <= t <= b.b and float(b.value(sig)[0]) <= 0.0 for b in bars)
        assert rows.stops(x, t) == want
        assert rows.violated(x, t).tolist() == [b.a <= t <= b.b and float(b.value(sig)[0]) <= 0.0 for b in bars]
        seen.add(want)
    assert seen == {True, False}
    assert not rows.stops(np.full(4, 9.0), 31)                       # after every window: never a stop
    assert not BarrierRows((), NL).stops(np.zeros(4), 0)


def test_cvxpy_problem_is_dpp_and_built_once():
    f = CBFFilter(barriers(NL_SPEC, {"p": 2, "q": 1}), NL, nl_dynamics, iso(1e-4), CBFConfig(backend="cvxpy"))
    prob = f.qp.problem
    assert prob.is_dpp()
    rng = np.random.default_rng(0)
    f.certify(np.zeros(4), np.ones(3), 3)
    param_prog = prob._cache.param_prog
    assert param_prog is not None
    for t in range(10):
        f.certify(rng.uniform(-0.5, 0.5, 4), rng.uniform(-1, 1, 3), t)
    assert f.qp.problem is prob and f.qp.builds == 1
    assert prob._cache.param_prog is param_prog       # never re-canonicalised


# ---------------------------------------------------------------- the linearisation itself
def test_central_differences_match_autograd():
    bax = load_robot("baxter")
    vars_ = [("p", 0), ("p", 1), ("p", 2), ("tilt", 0)]
    fd, ad = SignalLinearizer(bax, vars_, "central"), SignalLinearizer(bax, vars_, "autograd")
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0, x1 = rng.uniform(-1.5, 1.5, 14), rng.uniform(-1.5, 1.5, 14)
        a, b = fd(x0, x1), ad(x0, x1)
        for u, v in zip(a, b, strict=True):
            np.testing.assert_allclose(u, v, atol=1e-8)
    assert np.abs(b[2][:, 7:]).max() == 0.0     # the tool point does not depend on joint velocities
    # nor on the last wrist joint (a rotation about the tool axis): only 6 columns are perturbed
    assert fd.cols.tolist() == list(range(6)) and np.abs(b[2][:, 6]).max() == 0.0


def test_filter_callables_of_the_learned_model():
    from stlctl.learn import DynamicsModel

    torch.manual_seed(0)
    model = DynamicsModel(4, 2, hidden=(16, 16), dropout=0.2, sincos_pairs=((2, 3),))
    X = torch.randn(64, 4)
    U = torch.rand(64, 2) * 2 - 1
    model.set_normalisation(X, U, X + DT * torch.randn(64, 4))
    d_t, c_t = model.filter_callables(n_z=20, generator=torch.Generator().manual_seed(0), fast=False)
    d_n, c_n = model.filter_callables(n_z=20, fast=True)
    x, u = np.array([0.3, -0.2, 0.6, 0.8]), np.array([0.5, -0.4])
    (F_t, G_t), (F_n, G_n) = d_t(x), d_n(x)
    np.testing.assert_allclose(F_n, F_t.numpy(), atol=1e-5)
    np.testing.assert_allclose(G_n, G_t.numpy(), atol=1e-5)
    S_n = np.mean([(d_n(x), c_n(x, u))[1] for _ in range(400)], 0)
    S_t = np.mean([c_t(x, u).numpy() for _ in range(400)], 0)
    assert np.linalg.eigvalsh(S_n).min() >= -1e-12
    assert np.abs(S_n - S_t).max() <= 0.15 * np.abs(S_t).max()     # same distribution of masks
    f = CBFFilter(barriers(WALL, {"p": 2}), _robot(4, 2, {"p": (2, lambda X: X[..., 0:2])}), d_n, c_n)
    u_safe, info = f.certify(x, np.array([1.0, 0.0]), 0)
    assert info["sigma"][0] > 0 and np.all(np.abs(u_safe) <= 1.0)
    # from_model: the same filter, with cfg.n_z masks from the same seed
    g = CBFFilter.from_model(f.barriers, f.robot, model, CBFConfig(n_z=7), seed=3)
    h = CBFFilter(f.barriers, f.robot, *model.filter_callables(n_z=7, seed=3), CBFConfig(n_z=7))
    assert g.covariance.__self__.n_z == 7
    np.testing.assert_array_equal(g.certify(x, np.array([1.0, 0.0]), 0)[1]["sigma"],
                                  h.certify(x, np.array([1.0, 0.0]), 0)[1]["sigma"])


def test_no_barriers_passes_the_box_clipped_control():
    f = CBFFilter((), SI, si_dynamics, None, CBFConfig())
    u, info = f.certify(np.zeros(2), np.array([3.0, 0.5]), 0)
    assert u == pytest.approx([1.0, 0.5]) and info["status"] == "no active rows"
    assert f.barrier_values(np.zeros(2)).shape == (0,)


def test_config_is_checked():
    with pytest.raises(ValueError, match="weights"):
        make(WALL, weights=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="backend"):
        CBFConfig(backend="gurobi")
    with pytest.raises(ValueError, match="alpha"):
        CBFConfig(alpha=1.5)
    with pytest.raises(ValueError, match="does not define"):
        CBFFilter(barriers("safety = G[0, 5] (v.x <= 1)", {"v": 2}), SI, si_dynamics, None, CBFConfig())
