"""The hand-checkable cases of stl-semantics.md §6 (P1 .. L1), plus the engine's API contract."""

from __future__ import annotations

import math

import pytest
import torch
from robustness_helpers import P, X, Y, ge, le, num, signals

from stlctl.spec import ast as A
from stlctl.spec.robustness import HorizonError, MissingSignalError, compile_formula
from stlctl.spec.semantics import varnai_and, varnai_or

torch.set_num_threads(1)


def trace(f: A.Formula, sem: str = "classical", **kw) -> list[float]:
    """The root's valid-mode trace of a one-row batch."""
    sig = kw.pop("sig")
    rob = compile_formula(f, sem, **kw)
    tr = rob.traces(sig)["root"][0]
    assert rob(sig)[0].item() == pytest.approx(tr[0].item(), abs=1e-12)  # forward == trace at t = 0
    return tr.tolist()


def close(a: list[float], b: list[float], tol: float = 1e-6) -> bool:
    return len(a) == len(b) and all(abs(u - v) <= tol for u, v in zip(a, b, strict=True))


X023 = signals(x=[0, 2, 3])


# ---------------------------------------------------------------- classical


def test_P1_predicate():
    assert close(trace(ge(X, 1), sig=X023), [-1, 1, 2])


def test_N1_not():
    assert close(trace(A.Not(ge(X, 1)), sig=X023), [1, -1, -2])


def test_A1_and():
    assert close(trace(A.And((ge(X, 1), le(X, 2.5))), sig=X023), [-1, 0.5, -0.5])


def test_O1_or():
    assert close(trace(A.Or((ge(X, 1), le(X, 2.5))), sig=X023), [2.5, 1, 2])


def test_I1_implies():
    assert close(trace(A.Implies(ge(X, 1), ge(Y, 0)), sig=signals(x=[0, 2, 3], y=[-1, -1, 4])), [1, -1, 4])


def test_F1_eventually_valid_range_only():
    # truncation would append [-1, -2, -inf] and last-padding [-1, -2, -2]: valid mode has neither
    assert close(trace(A.Eventually(1, 3, ge(X, 2)), sig=signals(x=[0, 1, 3, 0, 1, 0])), [1, 1, -1])


def test_G1_always():
    assert close(trace(A.Always(0, 2, ge(X, 0.7)), sig=signals(x=[3, 2, 1, 0.5])), [0.3, -0.2])


def test_D1_duality():
    sig = signals(x=[3, 2, 1, 0.5])
    g = trace(A.Always(0, 2, A.Not(ge(X, 0.7))), sig=sig)
    f = trace(A.Not(A.Eventually(0, 2, ge(X, 0.7))), sig=sig)
    assert close(g, [-2.3, -1.3]) and close(f, [-2.3, -1.3])


def test_FG1_and_GF1_do_not_commute():
    sig = signals(x=[2, 0, 2, 0, 0])
    assert close(trace(A.Eventually(0, 1, A.Always(0, 1, ge(X, 1))), sig=sig), [-1, -1, -1])
    assert close(trace(A.Always(0, 1, A.Eventually(0, 1, ge(X, 1))), sig=sig), [1, 1, -1])


U_02 = A.Until(0, 2, ge(X, 0), ge(Y, 1))


def test_U1_strict_and_nonstrict_differ_in_sign():
    sig = signals(x=[2, 1, -1, 3], y=[0, 0, 3, 0])
    assert close(trace(U_02, sig=sig), [-1, -1])
    assert close(trace(U_02, sig=sig, strict_until=True), [1, 1])


def test_U2_phi_needed_from_t_not_t_plus_a():
    f = A.Until(1, 2, ge(X, 0), ge(Y, 1))
    sig = signals(x=[-1, 1, 2, 0], y=[0, 0, 2, 0])
    assert close(trace(f, sig=sig), [-1, 1])
    assert trace(f, sig=sig, strict_until=True)[0] == pytest.approx(-1)


def test_U3_valid_mode_no_large_number_tail():
    # stlcg would report [1, -1e6, -1e6]; the valid range has exactly one step
    assert close(trace(U_02, sig=signals(x=[1, 1, 1], y=[0, 0, 2])), [1])
    assert close(trace(U_02, sig=signals(x=[1, 1, 1], y=[0, 0, 2]), strict_until=True), [1])


def test_U4_zero_length_window():
    f = A.Until(0, 0, ge(X, 0), ge(Y, 1))
    sig = signals(x=[-0.5], y=[2])
    assert close(trace(f, sig=sig), [-0.5])
    assert close(trace(f, sig=sig, strict_until=True), [1])


@pytest.mark.parametrize(("formula", "hrz"), [
    (A.Eventually(1, 3, ge(X, 0)), 3),
    (A.Eventually(0, 1, A.Always(0, 1, ge(X, 0))), 2),
    (A.Until(1, 2, ge(X, 0), A.Always(0, 3, ge(Y, 0))), 5),
    (A.And((A.Always(2, 5, ge(X, 0)), A.Eventually(0, 1, ge(Y, 0)))), 5),
    (A.Not(A.Or((ge(X, 0), ge(Y, 0)))), 0),
])
@pytest.mark.parametrize("sem", ["classical", "sound", "lse"])
def test_H1_horizon_and_shortest_signal(formula, hrz, sem):
    rob = compile_formula(formula, sem)
    assert rob.horizon == hrz == A.horizon(formula)
    short = {"x": torch.zeros(2, hrz, 1), "y": torch.zeros(2, hrz, 1)}
    with pytest.raises(HorizonError) as exc:
        rob(short)
    assert exc.value.needed == hrz + 1 and exc.value.given == hrz
    assert f"at least {hrz + 1} samples" in str(exc.value) and f"got {hrz} samples" in str(exc.value)
    with pytest.raises(HorizonError):
        rob.traces(short)
    ok = {"x": torch.zeros(2, hrz + 1, 1), "y": torch.zeros(2, hrz + 1, 1)}
    assert rob(ok).shape == (2,)
    assert rob.traces(ok)["root"].shape == (2, 1)


# ---------------------------------------------------------------- sound (Varnai–Dimarogonas)


def va(vals, nu):
    return varnai_and(torch.tensor(vals, dtype=torch.float64), nu).item()


def vo(vals, nu):
    return varnai_or(torch.tensor(vals, dtype=torch.float64), nu).item()


def test_V1_varnai_and():
    assert va([1, 2], 1) == pytest.approx(1.268941, abs=1e-6)
    assert va([-1, 2], 1) == pytest.approx(-0.954935, abs=1e-6)
    assert va([0, 5], 1) == 0
    assert va([3, 3], 1) == pytest.approx(3, abs=1e-12)


def test_V1_through_a_compiled_conjunction():
    f = A.And((ge(X, 0), ge(Y, 0)))
    assert trace(f, "sound", nu=1.0, sig=signals(x=[1], y=[2]))[0] == pytest.approx(1.268941, abs=1e-6)
    assert trace(f, "sound", nu=1.0, sig=signals(x=[-1], y=[2]))[0] == pytest.approx(-0.954935, abs=1e-6)


def test_V2_varnai_nu2_and_or():
    assert va([1, 2, 3], 2) == pytest.approx(1.149063, abs=1e-6)
    assert va([-2, -1, 4], 2) == pytest.approx(-1.785305, abs=1e-6)
    assert vo([1, 2], 1) == pytest.approx(1.702899, abs=1e-6)


def test_V3_varnai_limits():
    assert va([1, 2], 10) == pytest.approx(1.0000454, abs=1e-7)
    assert va([1, 2], 100) == pytest.approx(1.0, abs=1e-12)
    assert va([-1, 2], 10) == pytest.approx(-1.0, abs=1e-7)


def test_V4_varnai_temporal():
    g, f = A.Always(0, 2, ge(X, 0)), A.Eventually(0, 2, ge(X, 0))
    assert trace(g, "sound", nu=1.0, sig=signals(x=[1, 2, 3]))[0] == pytest.approx(1.424790, abs=1e-6)
    assert trace(f, "sound", nu=1.0, sig=signals(x=[-1, -2, -3]))[0] == pytest.approx(-1.424790, abs=1e-6)
    assert trace(g, "sound", nu=5.0, sig=signals(x=[1, 2, 3]))[0] == pytest.approx(1.006783, abs=1e-6)
    u1 = trace(U_02, "sound", nu=1.0, sig=signals(x=[2, 1, -1, 3], y=[0, 0, 3, 0]))[0]
    assert u1 == pytest.approx(-0.897935, abs=1e-6)  # classical -1: same sign, other magnitude


def test_V5_flattening_pins_the_convention():
    sig = signals(x=[1], y=[2], z=[3])
    Z = A.Signal("z", 1)
    flat = A.And((ge(X, 0), ge(Y, 0), ge(Z, 0)))
    nested = A.And((ge(X, 0), A.And((ge(Y, 0), ge(Z, 0)))))  # flattened by the compiler
    opaque = A.And((ge(X, 0), A.Not(A.Not(A.And((ge(Y, 0), ge(Z, 0)))))))  # not flattened
    assert trace(flat, "sound", nu=1.0, sig=sig)[0] == pytest.approx(1.424790, abs=1e-6)
    assert trace(nested, "sound", nu=1.0, sig=sig)[0] == pytest.approx(1.424790, abs=1e-6)
    assert trace(opaque, "sound", nu=1.0, sig=sig)[0] == pytest.approx(1.277443, abs=1e-6)


# ---------------------------------------------------------------- lse


def test_L1_logsumexp_bias_and_unsoundness():
    zeros = signals(x=[0], y=[0])
    assert trace(A.Or((ge(X, 0), ge(Y, 0))), "lse", temperature=1.0, sig=zeros)[0] == pytest.approx(
        math.log(2), abs=1e-6)
    ten = signals(x=[0.1] * 10)
    assert trace(A.Always(0, 9, ge(X, 0)), "lse", temperature=10.0, sig=ten)[0] == pytest.approx(-0.130259, abs=1e-6)
    neg = signals(x=[-0.1] * 10)
    assert trace(A.Eventually(0, 9, ge(X, 0)), "lse", temperature=10.0, sig=neg)[0] == pytest.approx(
        0.130259, abs=1e-6)
    g = A.Always(0, 2, ge(X, 0))
    assert trace(g, "lse", temperature=1.0, sig=signals(x=[1, 2, 3]))[0] == pytest.approx(0.592394, abs=1e-6)
    assert trace(g, "lse", temperature=10.0, sig=signals(x=[1, 2, 3]))[0] == pytest.approx(0.999995, abs=1e-6)


# ---------------------------------------------------------------- predicates and regions


def test_expressions_and_regions():
    p = torch.tensor([[[0.5, 2.0], [3.0, -4.0]]], dtype=torch.float64)
    sig = {"p": p, "x": torch.tensor([[[1.0], [-2.0]]], dtype=torch.float64)}
    cases = [
        (ge(A.Call("norm", (P,)), 0), [math.hypot(0.5, 2), 5.0]),
        (ge(A.Call("dot", (P, A.VecConst((1.0, 2.0)))), 0), [4.5, -5.0]),
        (ge(A.Call("abs", (A.Index(P, 1),)), 0), [2.0, 4.0]),
        (ge(A.Call("sqrt", (A.BinOp("^", A.Index(P, 1), num(2)),)), 0), [2.0, 4.0]),
        (ge(A.Call("min", (A.Index(P, 0), A.Index(P, 1), X)), 0), [0.5, -4.0]),
        (ge(A.Call("max", (P,)), 0), [2.0, 3.0]),
        (ge(A.Index(A.BinOp("*", X, A.Vec((num(1.0), A.Neg(A.Index(P, 0))))), 1), 0), [-0.5, 6.0]),
        (ge(A.BinOp("/", A.Index(P, 0), num(2.0)), 0), [0.25, 1.5]),
        (A.InRegion(P, A.Box("b", (0.0, 0.0), (1.0, 3.0))), [0.5, -4.0]),  # min(.5, 2, .5, 1), min(3, -4, -2, 7)
        (A.InRegion(P, A.Box("b", (0.0, 0.0), (1.0, 3.0)), negated=True), [-0.5, 4.0]),
        (A.InRegion(P, A.Ball("o", (0.5, 2.0), 1.0)), [1.0, 1.0 - math.hypot(2.5, 6.0)]),
        (A.InRegion(P, A.Ball("o", (0.5, 2.0), 1.0), negated=True), [-1.0, math.hypot(2.5, 6.0) - 1.0]),
        (ge(num(2.0), num(0.5)), [1.5, 1.5]),  # a constant predicate is a constant trace
    ]
    for f, want in cases:
        assert close(compile_formula(f).traces(sig)["root"][0].tolist(), want, 1e-12), f


def test_peer_defect_point_six_minus_x():
    # stlcg/stlcg++ computed `x <= 0.6` as x - 0.6; the AST carries mu = 0.6 - x and must be obeyed
    sig = signals(x=[0.1, 1.0])
    assert close(trace(le(X, 0.6), sig=sig), [0.5, -0.4], 1e-12)
    assert close(trace(ge(num(0.6), X), sig=sig), [0.5, -0.4], 1e-12)


def test_region_gradients_split_and_are_finite_at_the_centre():
    p = torch.tensor([[[0.5, 0.5]]], dtype=torch.float64, requires_grad=True)
    f = A.InRegion(P, A.Box("b", (0.0, 0.0), (1.0, 1.0)))
    (g,) = torch.autograd.grad(compile_formula(f)({"p": p}).sum(), p)
    assert torch.allclose(g, torch.zeros_like(g))  # all four margins tie: +1/4 -1/4 per axis
    ball = A.InRegion(P, A.Ball("o", (0.5, 0.5), 1.0))
    (g,) = torch.autograd.grad(compile_formula(ball, "sound")({"p": p}).sum(), p)
    assert torch.isfinite(g).all()


# ---------------------------------------------------------------- API contract


def test_traces_keys_shapes_and_flattened_inner_nodes():
    f = A.And((A.Always(0, 2, ge(X, 0)), A.And((ge(Y, 1), A.Until(0, 1, ge(X, 0), A.Not(ge(Y, 0)))))))
    rob = compile_formula(f, "sound")
    tr = rob.traces(signals(x=[1, 2, 3, 4, 5], y=[0, 1, 2, 3, 4]))
    want = {"root": 3, "root.0": 3, "root.0.child": 5, "root.1": 4, "root.1.0": 5, "root.1.1": 4,
            "root.1.1.lhs": 5, "root.1.1.rhs": 5, "root.1.1.rhs.child": 5}
    assert {k: v.shape[1] for k, v in tr.items()} == want
    assert list(tr)[0] == "root"


def test_missing_and_malformed_signals():
    rob = compile_formula(A.And((ge(X, 0), ge(Y, 0))))
    with pytest.raises(MissingSignalError) as exc:
        rob({"x": torch.zeros(1, 3, 1)})
    assert isinstance(exc.value, KeyError) and "'y'" in str(exc.value) and "'x'" in str(exc.value)
    with pytest.raises(ValueError, match="shape"):
        rob({"x": torch.zeros(1, 3, 2), "y": torch.zeros(1, 3, 1)})
    with pytest.raises(ValueError, match="differ"):
        rob({"x": torch.zeros(1, 3, 1), "y": torch.zeros(1, 4, 1)})
    with pytest.raises(ValueError, match="unknown semantics"):
        compile_formula(ge(X, 0), "fuzzy")


def test_constants_true_false_and_dtype_device_follow_inputs():
    f = A.Until(0, 2, A.BoolConst(True), ge(X, 1))  # = F[0,2] (x >= 1) in classical
    sig = signals(x=[0, 0, 3])
    assert trace(f, sig=sig)[0] == pytest.approx(2.0)
    assert compile_formula(A.BoolConst(False))(sig).item() == -1e6
    box = A.InRegion(P, A.Box("b", (0.65, 0.5), (0.75, 0.6)))
    rob = compile_formula(box)
    p64 = torch.tensor([[[0.7, 0.55]]], dtype=torch.float64)
    v64 = rob({"p": p64})
    assert v64.dtype == torch.float64 and v64.item() == pytest.approx(0.05, abs=1e-15)  # exact constants
    v32 = rob({"p": p64.float()})
    assert v32.dtype == torch.float32 and v32.item() == pytest.approx(0.05, abs=1e-6)
    rob.to(torch.float64)
    assert rob({"p": p64}).item() == pytest.approx(0.05, abs=1e-15)


def test_compile_errors_name_the_problem():
    with pytest.raises(ValueError, match="vector lengths"):
        compile_formula(ge(A.Call("norm", (A.BinOp("-", P, A.VecConst((1.0, 2.0, 3.0))),)), 0))
    with pytest.raises(ValueError, match="dimension"):
        compile_formula(A.InRegion(P, A.Box("b", (0.0,), (1.0,))))
    with pytest.raises(ValueError, match="interval"):
        compile_formula(A.Always(3, 1, ge(X, 0)))
