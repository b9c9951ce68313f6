"""rtamt 0.4.10 (discrete time, offline) as an oracle for classical robustness, and the peer defects.

rtamt truncates windows at the end of the trace and its Until is the strict variant, so we compare
with ``strict_until=True`` on the valid range ``t = 0 .. T - hrz``, where no window is truncated and
both must agree exactly (stl-semantics.md §1.4).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robustness_helpers import ATOM_KINDS, P, X, Y, formulas, ge, le, num, signal_arrays, signals, to_torch

from stlctl.spec import ast as A
from stlctl.spec.robustness import compile_formula

rtamt = pytest.importorskip("rtamt")
torch.set_num_threads(1)
VARS = ("x", "y", "p0", "p1")


# ---------------------------------------------------------------- AST -> rtamt text


def _num(v: float) -> str:
    s = f"{abs(v):.12f}".rstrip("0").rstrip(".") or "0"
    return f"(0 - {s})" if v < 0 else s


def _vec(e: A.Expr) -> list[str]:
    """Components of a vector expression."""
    if isinstance(e, A.Signal):
        return [f"{e.name}{i}" for i in range(e.dim)]
    if isinstance(e, A.VecConst):
        return [_num(v) for v in e.values]
    if isinstance(e, A.Vec):
        return [_expr(i) for i in e.items]
    if isinstance(e, A.Neg):
        return [f"(0 - {c})" for c in _vec(e.expr)]
    if isinstance(e, A.BinOp):
        lv = _vec(e.lhs) if e.lhs.shape else None
        rv = _vec(e.rhs) if e.rhs.shape else None
        n = len(lv or rv)  # type: ignore[arg-type]
        ls = lv or [_expr(e.lhs)] * n
        rs = rv or [_expr(e.rhs)] * n
        return [f"({a} {e.op} {b})" for a, b in zip(ls, rs, strict=True)]
    raise ValueError(f"no rtamt form for vector {type(e).__name__}")


def _expr(e: A.Expr) -> str:
    if isinstance(e, A.Num):
        return _num(e.value)
    if isinstance(e, A.Signal):
        if e.dim != 1:
            raise ValueError("vector signal used as a scalar")
        return e.name
    if isinstance(e, A.Index):
        return _vec(e.expr)[e.index]
    if isinstance(e, A.Neg):
        return f"(0 - {_expr(e.expr)})"
    if isinstance(e, A.BinOp):
        if e.shape:
            raise ValueError("vector-valued binop used as a scalar")
        if e.op == "^":
            return f"pow({_expr(e.lhs)}, {_expr(e.rhs)})"
        return f"({_expr(e.lhs)} {e.op} {_expr(e.rhs)})"
    if isinstance(e, A.Call):
        if e.fn == "abs":
            return f"abs({_expr(e.args[0])})"
        if e.fn == "sqrt":
            return f"sqrt({_expr(e.args[0])})"
        if e.fn == "norm":
            return "sqrt(" + " + ".join(f"({c})*({c})" for c in _vec(e.args[0])) + ")"
        if e.fn == "dot":
            return "(" + " + ".join(f"({a})*({b})" for a, b in zip(_vec(e.args[0]), _vec(e.args[1]), strict=True)) + ")"
    raise ValueError(f"no rtamt form for {e}")


def to_rtamt(f: A.Formula) -> str:
    if isinstance(f, A.Predicate):
        op = {">=": ">=", ">": ">", "<=": "<=", "<": "<"}[f.op]
        return f"(({_expr(f.lhs)}) {op} ({_expr(f.rhs)}))"
    if isinstance(f, A.InRegion):
        comps = _vec(f.expr) if f.expr.shape else [_expr(f.expr)]
        reg = f.region
        if isinstance(reg, A.Box):
            inside = " and ".join(f"({c} >= {_num(lo)}) and ({c} <= {_num(hi)})"
                                  for c, lo, hi in zip(comps, reg.lo, reg.hi, strict=True))
        else:
            d = " + ".join(f"({c} - {_num(m)})*({c} - {_num(m)})" for c, m in zip(comps, reg.center, strict=True))
            inside = f"(sqrt({d}) <= {_num(reg.radius)})"
        return f"(not ({inside}))" if f.negated else f"({inside})"
    if isinstance(f, A.Not):
        return f"(not {to_rtamt(f.child)})"
    if isinstance(f, (A.And, A.Or)):
        return "(" + f" {'and' if isinstance(f, A.And) else 'or'} ".join(to_rtamt(c) for c in f.children) + ")"
    if isinstance(f, A.Implies):
        return f"({to_rtamt(f.lhs)} -> {to_rtamt(f.rhs)})"
    if isinstance(f, A.Eventually):
        return f"(eventually[{f.a}:{f.b}] {to_rtamt(f.child)})"
    if isinstance(f, A.Always):
        return f"(always[{f.a}:{f.b}] {to_rtamt(f.child)})"
    if isinstance(f, A.Until):
        return f"({to_rtamt(f.lhs)} until[{f.a}:{f.b}] {to_rtamt(f.rhs)})"
    raise ValueError(f"no rtamt form for {type(f).__name__}")


def rtamt_trace(f: A.Formula, cols: dict[str, list[float]]) -> np.ndarray:
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for v in VARS:
        spec.declare_var(v, "float")
    spec.spec = to_rtamt(f)
    spec.parse()
    # One extra sample at the end: rtamt 0.4.10 fails on a one-sample trace, and a sample after the
    # end changes nothing on the valid range that we compare.
    n = len(next(iter(cols.values())))
    data = {"time": list(range(n + 1)), **{v: [*cols.get(v, [0.0] * n), 0.0] for v in VARS}}
    return np.array([v for _, v in spec.evaluate(data)], dtype=np.float64)[:n]


def columns(sig: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """One row of engine signals -> rtamt's per-variable lists (p -> p0, p1)."""
    out = {"x": sig["x"][:, 0].tolist(), "y": sig["y"][:, 0].tolist()}
    out.update({f"p{i}": sig["p"][:, i].tolist() for i in range(sig["p"].shape[1])})
    return out


# ---------------------------------------------------------------- random formulas vs rtamt

RTAMT_KINDS = tuple(k for k in ATOM_KINDS if k != "minmax")  # rtamt has no min/max of expressions


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(f=formulas(kinds=RTAMT_KINDS), extra=st.integers(0, 3), data=st.data())
def test_classical_strict_matches_rtamt_on_the_valid_range(f, extra, data):
    h = A.horizon(f)
    sig = data.draw(signal_arrays(h + 1 + extra, 1))
    ours = compile_formula(f, "classical", strict_until=True).traces(to_torch(sig))["root"][0].numpy()
    theirs = rtamt_trace(f, columns({k: v[0] for k, v in sig.items()}))
    assert len(ours) == h + 1 + extra - h
    np.testing.assert_allclose(ours, theirs[: len(ours)], rtol=1e-9, atol=1e-9, err_msg=to_rtamt(f))


def test_rtamt_until_is_strict_ours_defaults_to_nonstrict():
    f = A.Until(0, 2, ge(X, 0), ge(Y, 1))  # U1 of the semantics notes
    cols = {"x": [2.0, 1.0, -1.0, 3.0], "y": [0.0, 0.0, 3.0, 0.0]}
    s = signals(**cols)
    assert rtamt_trace(f, cols)[0] == 1.0
    assert compile_formula(f, strict_until=True)(s).item() == 1.0
    assert compile_formula(f)(s).item() == -1.0


# ---------------------------------------------------------------- peer defects (paper-notes.md)


def test_point_six_minus_x_both_spellings():
    """stlcg/stlcg++ computed ``x <= 0.6`` as ``x - 0.6``; ours and rtamt give ``0.6 - x``."""
    cols = {"x": [0.1, 0.6, 1.0, -2.0]}
    want = np.array([0.5, 0.0, -0.4, 2.6])
    for f in (le(X, 0.6), ge(num(0.6), X)):
        ours = compile_formula(f).traces(signals(**cols))["root"][0].numpy()
        np.testing.assert_allclose(ours, want, atol=1e-12)
        np.testing.assert_allclose(rtamt_trace(f, cols), want, atol=1e-12)
    for sem in ("sound", "lse"):  # atoms are exact in every semantics
        np.testing.assert_allclose(compile_formula(le(X, 0.6), sem).traces(signals(**cols))["root"][0], want,
                                   atol=1e-12)


@pytest.mark.parametrize("sem", ["classical", "sound", "lse"])
def test_end_of_trace_windows_read_real_samples(sem):
    """stlcg++ padded bounded always with -1e9 at the end; valid mode never pads."""
    cols = {"x": [5.0, 5.0, 5.0, 1.0, 2.0, 3.0]}
    f = A.Always(0, 2, ge(X, 0))
    tr = compile_formula(f, sem).traces(signals(**cols))["root"][0]
    assert tr.shape == (4,)  # t = 0 .. T - hrz, nothing past it
    assert tr.abs().max() < 10  # no +-1e9 / 1e6 / inf padding anywhere
    last = compile_formula(f, sem)(signals(x=cols["x"][3:])).item()
    assert tr[-1].item() == pytest.approx(last, abs=1e-12)  # the last window is x[3..5] itself
    if sem == "classical":
        assert tr[-1].item() == 1.0
        np.testing.assert_allclose(tr.numpy(), rtamt_trace(f, cols)[:4], atol=1e-12)


@pytest.mark.parametrize("sem", ["classical", "sound"])
def test_implication_with_a_premise_that_holds_exactly(sem):
    """rtamt #196: premise robustness 0. The value must be classical max(-0, rho_b), never a
    constant 0: +3 when the consequent holds by 3; 0 (inconclusive, not "satisfied") when it fails."""
    f = A.Implies(ge(X, 1), ge(Y, 2))
    rob = compile_formula(f, sem)
    holds = rob(signals(x=[1.0], y=[5.0])).item()
    fails = rob(signals(x=[1.0], y=[-6.0])).item()
    if sem == "classical":
        assert holds == 3.0
        assert rtamt_trace(f, {"x": [1.0], "y": [5.0]})[0] == 3.0
    assert holds > 0
    assert fails == 0.0 and not fails > 0  # a verdict `rho > 0` does not call it satisfied
    assert rob(signals(x=[1.5], y=[-6.0])).item() < 0  # premise holds strictly: violated


@pytest.mark.parametrize("sem", ["classical", "sound", "lse"])
def test_repeated_evaluation_is_identical(sem):
    """rtamt #85: state leaked between evaluations. A compiled formula holds no signal state."""
    f = A.And((A.Eventually(0, 3, A.Always(0, 2, A.InRegion(P, A.Box("b", (0.0, 0.0), (1.0, 1.0))))),
               A.Until(1, 3, ge(X, -1), le(Y, 0.5))))
    rob = compile_formula(f, sem)
    g = torch.Generator().manual_seed(1)
    s1 = {"p": torch.rand(4, 10, 2, generator=g), "x": torch.randn(4, 10, 1, generator=g),
          "y": torch.randn(4, 10, 1, generator=g)}
    s2 = {k: v.flip(1) for k, v in s1.items()}
    first, t1 = rob(s1), rob.traces(s1)
    rob(s2)
    rob.traces(s2)
    assert torch.equal(rob(s1), first)
    assert all(torch.equal(v, t1[k]) for k, v in rob.traces(s1).items())


@pytest.mark.parametrize("sem", ["classical", "sound", "lse"])
def test_bounded_operators_respect_both_bounds(sem):
    """argus 0.1.4 ignored the upper bound of bounded F/G."""
    rob = lambda f, x: compile_formula(f, sem)(signals(x=x)).item()  # noqa: E731
    assert rob(A.Eventually(0, 2, ge(X, 1)), [0, 0, 0, 5]) < 0  # the 5 at t = 3 is outside [0, 2]
    assert rob(A.Always(0, 2, ge(X, 1)), [2, 2, 2, -5]) > 0
    assert rob(A.Eventually(1, 2, ge(X, 1)), [5, 0, 0]) < 0  # and the lower bound: t = 0 is outside
    assert rob(A.Always(1, 2, ge(X, 1)), [-5, 2, 2]) > 0
    if sem == "classical":
        assert rob(A.Eventually(0, 2, ge(X, 1)), [0, 0, 0, 5]) == -1.0
        assert rtamt_trace(A.Eventually(0, 2, ge(X, 1)), {"x": [0.0, 0.0, 0.0, 5.0]})[0] == -1.0
