"""Property tests of the robustness engine (stl-semantics.md §6, items 1-11), float64.

Random formulas (depth <= 3, intervals inside [0, 4]) over x, y (scalars) and p (2-vector), random
signals either continuous or on a coarse grid (so that ties and exact zeros happen often).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from robustness_helpers import (
    MONO_OPS,
    X,
    Y,
    agg_and,
    atoms,
    formulas,
    ge,
    node_paths,
    num,
    ref_trace,
    row,
    signal_arrays,
    to_torch,
)

from stlctl.spec import ast as A
from stlctl.spec.robustness import HorizonError, compile_formula
from stlctl.spec.semantics import varnai_and

torch.set_num_threads(1)
SEMS = ("classical", "sound", "lse")
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def case(draw, B: int = 1, extra: int = 3, **kw):
    """A formula and signals long enough for it (T+1 = hrz + 1 .. hrz + 1 + extra samples)."""
    f = draw(formulas(**kw))
    T1 = A.horizon(f) + 1 + draw(st.integers(0, extra))
    return f, draw(signal_arrays(T1, B))


def values(f, sig, sem, **kw) -> dict[str, np.ndarray]:
    return {k: v.detach().numpy() for k, v in compile_formula(f, sem, **kw).traces(to_torch(sig)).items()}


# 1 ---------------------------------------------------------------- differential test


@pytest.mark.parametrize("strict", [False, True])
@pytest.mark.parametrize("sem", SEMS)
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=case(B=2, consts_ok=True))
def test_every_node_matches_the_brute_force_reference(sem, strict, data):
    f, sig = data
    tr = values(f, sig, sem, strict_until=strict)
    paths = node_paths(f)
    assert set(tr) == set(paths)
    for path, node in paths.items():
        for b in range(2):
            want = ref_trace(node, row(sig, b), sem, strict)
            np.testing.assert_allclose(tr[path][b], want, rtol=1e-9, atol=1e-9, err_msg=path)


# 2 ---------------------------------------------------------------- soundness


@FAST
@given(data=case(B=3))
def test_sound_has_the_classical_sign_at_every_node_and_time(data):
    f, sig = data
    for strict in (False, True):
        cl = values(f, sig, "classical", strict_until=strict)
        for nu in (0.5, 5.0):
            so = values(f, sig, "sound", nu=nu, strict_until=strict)
            for k in cl:
                np.testing.assert_array_equal(np.sign(so[k]), np.sign(cl[k]), err_msg=k)


# 3 ---------------------------------------------------------------- convergence, bias bounds


@settings(max_examples=200, deadline=None)
@given(r=st.lists(st.floats(-100, 100, allow_subnormal=False), min_size=1, max_size=8),
       nu=st.sampled_from([0.5, 1.0, 10.0, 100.0, 1000.0]))
def test_single_varnai_and_within_its_bound_of_min(r, nu):
    """|AND_nu(r) - min r| <= |min r| (m - 1) / (e nu): the weights of the relative gaps decay."""
    m, s = len(r), min(r)
    v = varnai_and(torch.tensor(r, dtype=torch.float64), nu).item()
    assert s - 1e-12 * abs(s) <= v
    assert abs(v - s) <= abs(s) * (m - 1) / (math.e * nu) * (1 + 1e-9) + 1e-300


@FAST
@given(data=case())
def test_sound_converges_to_classical_as_nu_grows(data):
    f, sig = data
    cl = values(f, sig, "classical")["root"]
    errs = [np.abs(values(f, sig, "sound", nu=nu)["root"] - cl).max() for nu in (1.0, 10.0, 100.0, 1e3, 1e4)]
    scale = max(1.0, np.abs(cl).max())
    assert errs[-1] <= 1e-2 * scale
    assert errs[-1] <= errs[0] + 1e-12


def lse_bound(f: A.Formula, tau: float) -> float:
    """Upper bound on |lse - classical|: smin/smax are 1-Lipschitz, each adds at most ln(m)/tau."""
    b = lambda g: lse_bound(g, tau)  # noqa: E731
    ln = lambda m: math.log(m) / tau  # noqa: E731
    if isinstance(f, A.InRegion):
        return ln(2 * f.region.dim) if isinstance(f.region, A.Box) else 0.0
    if isinstance(f, (A.Predicate, A.BoolConst)):
        return 0.0
    if isinstance(f, A.Not):
        return b(f.child)
    if isinstance(f, (A.And, A.Or)):
        flat, todo = [], list(f.children)
        while todo:
            c = todo.pop()
            todo += c.children if type(c) is type(f) else []
            flat += [] if type(c) is type(f) else [c]
        return ln(len(flat)) + max(b(c) for c in flat)
    if isinstance(f, A.Implies):
        return ln(2) + max(b(f.lhs), b(f.rhs))
    if isinstance(f, (A.Eventually, A.Always)):
        return ln(f.b - f.a + 1) + b(f.child)
    return ln(f.b - f.a + 1) + ln(2) + max(ln(f.b + 1) + b(f.lhs), b(f.rhs))


@FAST
@given(data=case())
def test_lse_error_within_the_summed_logsumexp_bias(data):
    f, sig = data
    cl = values(f, sig, "classical")
    for tau in (1.0, 10.0):
        ls = values(f, sig, "lse", temperature=tau)
        for path, node in node_paths(f).items():
            assert np.abs(ls[path] - cl[path]).max() <= lse_bound(node, tau) + 1e-9, path


@settings(max_examples=100, deadline=None)
@given(r=st.lists(st.floats(-10, 10), min_size=1, max_size=10), tau=st.sampled_from([1.0, 10.0]))
def test_single_lse_or_bias(r, tau):
    f = A.Eventually(0, len(r) - 1, ge(X, 0))
    v = compile_formula(f, "lse", temperature=tau)({"x": torch.tensor(r, dtype=torch.float64).reshape(1, -1, 1)})
    gap = v.item() - max(r)
    assert -1e-12 <= gap <= math.log(len(r)) / tau + 1e-12


# 4 ---------------------------------------------------------------- monotonicity


@pytest.mark.parametrize("sem", ["classical", "lse"])
@FAST
@given(data=case(ops=MONO_OPS, monotone=True), where=st.integers(0, 10**6), delta=st.floats(0.01, 2.0))
def test_raising_a_signal_never_lowers_negation_free_robustness(sem, data, where, delta):
    f, sig = data
    name = ["x", "y", "p"][where % 3]
    up = {k: v.copy() for k, v in sig.items()}
    flat = up[name].reshape(-1)
    flat[where % flat.size] += delta
    lo, hi = values(f, sig, sem), values(f, up, sem)
    for k in lo:
        assert (hi[k] >= lo[k] - 1e-12).all(), k


@settings(max_examples=100, deadline=None)
@given(r=st.lists(st.floats(-10, 10).filter(lambda v: abs(v) > 1e-3), min_size=2, max_size=6),
       nu=st.sampled_from([1.0, 5.0, 20.0]))
def test_sound_gradient_wrt_the_argmin_is_positive(r, nu):
    x = torch.tensor(r, dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(varnai_and(x, nu), x)
    assert g[int(np.argmin(r))] > 0


# 5 ---------------------------------------------------------------- dualities and identities


@pytest.mark.parametrize("sem", SEMS)
@FAST
@given(data=case(depth=2), a=st.integers(0, 2), w=st.integers(0, 2), other=atoms())
def test_dualities(sem, data, a, w, other):
    f, sig = data
    s = to_torch(sig)
    T1 = s["x"].shape[1]
    ev = lambda g: compile_formula(g, sem)(s)  # noqa: E731
    torch.testing.assert_close(ev(A.Not(A.Not(f))), ev(f), rtol=1e-12, atol=1e-12)
    # not-not keeps f opaque: an or inside the or would be flattened into a 3-ary aggregation
    nn_f = A.Not(A.Not(f))
    torch.testing.assert_close(ev(A.Or((nn_f, other))), -ev(A.And((A.Not(f), A.Not(other)))),
                               rtol=1e-12, atol=1e-12)
    if A.horizon(f) + a + w + 1 <= T1:
        g = A.Always(a, a + w, f)
        torch.testing.assert_close(ev(g), -ev(A.Eventually(a, a + w, A.Not(f))), rtol=1e-12, atol=1e-12)


NO_UNTIL = ("not", "and", "or", "implies", "F", "G")


@FAST
@given(f=formulas(depth=2, ops=NO_UNTIL), other=formulas(depth=1, ops=NO_UNTIL), a=st.integers(0, 2),
       w=st.integers(0, 2), extra=st.integers(0, 2), seed=st.data())
def test_classical_identities(f, other, a, w, extra, seed):
    """F = true U f (both variants); NS(f, g) = S(f, f and g); G[a,b] = shift_a G[0,b-a] (classical).

    Until-free operands: ``strict_until`` switches every Until of a formula at once."""
    b = a + w
    T1 = max(A.horizon(f), A.horizon(other)) + b + 1 + extra
    s = to_torch(seed.draw(signal_arrays(T1, 2)))
    tr = lambda g, **kw: compile_formula(g, **kw).traces(s)["root"]  # noqa: E731
    F = tr(A.Eventually(a, b, f))
    torch.testing.assert_close(F, tr(A.Until(a, b, A.BoolConst(True), f)))
    torch.testing.assert_close(F, tr(A.Until(a, b, A.BoolConst(True), f), strict_until=True))
    torch.testing.assert_close(tr(A.Until(a, b, f, other)),
                               tr(A.Until(a, b, f, A.And((f, other))), strict_until=True))
    g, g0 = tr(A.Always(a, b, f)), tr(A.Always(0, w, f))
    torch.testing.assert_close(g, g0[:, a : a + g.shape[1]])


# 6 ---------------------------------------------------------------- homogeneity


def scale(f: A.Formula, c: float) -> A.Formula:
    """Multiply every predicate's robustness by c."""
    if isinstance(f, A.Predicate):
        return A.Predicate(mu=A.BinOp("*", num(c), f.mu), lhs=f.lhs, op=f.op, rhs=f.rhs)
    kw = {}
    for field in ("child", "lhs", "rhs"):
        if hasattr(f, field):
            kw[field] = scale(getattr(f, field), c)
    if isinstance(f, (A.And, A.Or)):
        kw["children"] = tuple(scale(x, c) for x in f.children)
    return type(f)(**{**{k: getattr(f, k) for k in f.__dataclass_fields__ if k != "pos"}, **kw})


@pytest.mark.parametrize("sem", ["classical", "sound"])
@FAST
@given(data=case(regions=False), c=st.sampled_from([0.01, 0.5, 3.0, 100.0]))
def test_positive_homogeneity(sem, data, c):
    f, sig = data
    base, scaled = values(f, sig, sem)["root"], values(scale(f, c), sig, sem)["root"]
    np.testing.assert_allclose(scaled, c * base, rtol=1e-9, atol=1e-12)


def test_lse_is_not_homogeneous():
    f = A.Always(0, 2, ge(X, 0))
    s = {"x": torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64).reshape(1, 3, 1)}
    v1, v10 = compile_formula(f, "lse", temperature=1.0)(s), compile_formula(scale(f, 10.0), "lse", temperature=1.0)(s)
    assert abs(v10.item() - 10 * v1.item()) > 1.0


# 7, 9 ---------------------------------------------------------------- shifts, batching, precision


@pytest.mark.parametrize("sem", SEMS)
@FAST
@given(data=case(B=3))
def test_time_shift_batching_and_float32(sem, data):
    f, sig = data
    rob = compile_formula(f, sem, strict_until=True)
    s = to_torch(sig)
    full = rob.traces(s)["root"]
    for t in range(full.shape[1]):
        torch.testing.assert_close(rob({k: v[:, t:] for k, v in s.items()}), full[:, t], rtol=1e-12, atol=1e-12)
    for b in range(3):
        torch.testing.assert_close(rob({k: v[b : b + 1] for k, v in s.items()}), full[b : b + 1, 0],
                                   rtol=1e-12, atol=1e-12)
    v32 = rob({k: v.float() for k, v in s.items()})
    assert v32.dtype == torch.float32
    np.testing.assert_allclose(v32.double().numpy(), full[:, 0].numpy(), rtol=1e-4, atol=1e-4)


# 10 ---------------------------------------------------------------- gradients


@pytest.mark.parametrize("sem", ["sound", "lse"])
@settings(max_examples=15, deadline=None, derandomize=True)
@given(data=case(B=2, extra=1))
def test_gradcheck_whole_formulas(sem, data):
    f, sig = data
    assume(not any(np.isin(v, [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5]).any() for v in sig.values()))  # generic
    rob = compile_formula(f, sem, nu=2.0, temperature=3.0)
    names = sorted(sig)
    leaves = tuple(torch.tensor(sig[k], dtype=torch.float64, requires_grad=True) for k in names)
    assert torch.autograd.gradcheck(lambda *xs: rob(dict(zip(names, xs, strict=True))), leaves, atol=1e-6)


SPECIAL = [0.0, 0.0, 1e-12, -1e-12, 1e6, -1e6, 1.0, 1.0]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("sem", SEMS)
@settings(max_examples=20, deadline=None)
@given(f=formulas(depth=3), picks=st.lists(st.sampled_from(SPECIAL), min_size=60, max_size=60))
def test_no_nan_or_inf_gradient_at_ties_zero_tiny_huge(sem, dtype, f, picks):
    T1 = A.horizon(f) + 2
    vals = np.resize(np.asarray(picks), 2 * T1 * 4).reshape(2, T1, 4)
    sig = {"x": vals[..., :1], "y": vals[..., 1:2], "p": vals[..., 2:]}
    s = to_torch(sig, dtype, grad=True)
    out = compile_formula(f, sem).traces(s)["root"]
    grads = torch.autograd.grad(out.sum(), list(s.values()), allow_unused=True)
    assert torch.isfinite(out).all()
    assert all(g is None or torch.isfinite(g).all() for g in grads)


@pytest.mark.parametrize("sem", SEMS)
def test_a_two_way_tie_splits_the_gradient_in_halves(sem):
    for f, sig in [
        (A.And((ge(X, 0), ge(Y, 0))), {"x": [[[1.0]]], "y": [[[1.0]]]}),
        (A.Or((ge(X, 0), ge(Y, 0))), {"x": [[[-2.0]]], "y": [[[-2.0]]]}),
        (A.And((ge(X, 0), ge(Y, 0))), {"x": [[[0.0]]], "y": [[[0.0]]]}),
        (A.Always(0, 1, ge(X, 0)), {"x": [[[0.5], [0.5]]]}),
        (A.Eventually(0, 1, ge(X, 0)), {"x": [[[-3.0], [-3.0]]]}),
    ]:
        s = to_torch({k: np.asarray(v) for k, v in sig.items()}, grad=True)
        grads = torch.autograd.grad(compile_formula(f, sem)(s).sum(), list(s.values()))
        for g in grads:
            torch.testing.assert_close(g, torch.full_like(g, 0.5), rtol=0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(r=st.lists(st.floats(-10, 10).filter(lambda v: abs(v) > 1e-2), min_size=2, max_size=5),
       nu=st.sampled_from([0.5, 2.0, 10.0]))
def test_gradcheck_varnai_aggregation(r, nu):
    assume(len(set(np.round(r, 3))) == len(r))  # away from ties (not differentiable there for m > 2)
    x = torch.tensor(r, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda v: varnai_and(v, nu), (x,))
    v = agg_and(r, "sound", nu)
    assert varnai_and(x, nu).item() == pytest.approx(v, rel=1e-12, abs=1e-300)


# 11 ---------------------------------------------------------------- horizon


@FAST
@given(f=formulas())
def test_horizon_is_the_smallest_valid_length(f):
    rob = compile_formula(f)
    h = rob.horizon
    assert h == A.horizon(f)
    with pytest.raises(HorizonError):
        rob({"x": torch.zeros(1, h, 1), "y": torch.zeros(1, h, 1), "p": torch.zeros(1, h, 2)})
    out = rob.traces({"x": torch.zeros(1, h + 1, 1), "y": torch.zeros(1, h + 1, 1), "p": torch.zeros(1, h + 1, 2)})
    nodes = node_paths(f)
    assert all(v.shape[1] == h + 1 - A.horizon(nodes[k]) for k, v in out.items())
