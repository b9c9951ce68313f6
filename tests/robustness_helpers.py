"""Shared by the robustness tests: AST builders, a brute-force reference, hypothesis strategies.

The reference evaluates ``rho(phi, t)`` one time step at a time with plain Python floats, straight
from the definitions (stl-semantics.md §2 for classical, the scalar three-branch formula of §3.1 for
sound, logsumexp of §4 for lse), with the same conventions as the engine: n-ary and/or flattened
into one aggregation, one aggregation per temporal window, Until in the nested
"prefix-conjunction, then pair with psi" form. It shares no code with ``stlctl.spec``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from hypothesis import strategies as st

from stlctl.spec import ast as A

X, Y, P = A.Signal("x", 1), A.Signal("y", 1), A.Signal("p", 2)
GRID = (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5)


# ---------------------------------------------------------------- builders


def num(v: float) -> A.Num:
    return A.Num(float(v))


def ge(lhs: A.Expr, c: float | A.Expr) -> A.Predicate:
    """``lhs >= c`` with robustness ``lhs - c``."""
    rhs = c if isinstance(c, A.Expr) else num(c)
    return A.Predicate(mu=A.BinOp("-", lhs, rhs), lhs=lhs, op=">=", rhs=rhs)


def le(lhs: A.Expr, c: float | A.Expr) -> A.Predicate:
    """``lhs <= c`` with robustness ``c - lhs``."""
    rhs = c if isinstance(c, A.Expr) else num(c)
    return A.Predicate(mu=A.BinOp("-", rhs, lhs), lhs=lhs, op="<=", rhs=rhs)


def signals(**cols) -> dict[str, torch.Tensor]:
    """``x=[...]`` (a scalar signal, one row) or ``p=[[..],[..]]`` -> {name: (1, T+1, d)} float64."""
    out = {}
    for k, v in cols.items():
        a = torch.as_tensor(v, dtype=torch.float64)
        out[k] = a.reshape(1, -1, 1) if a.ndim == 1 else a.reshape(1, *a.shape)
    return out


def node_paths(f: A.Formula, path: str = "root") -> dict[str, A.Formula]:
    """Every node with the path that ``Robustness.traces`` uses for it."""
    out = {path: f}
    if isinstance(f, (A.And, A.Or)):
        for i, c in enumerate(f.children):
            out.update(node_paths(c, f"{path}.{i}"))
    elif isinstance(f, (A.Not, A.Eventually, A.Always)):
        out.update(node_paths(f.child, f"{path}.child"))
    elif isinstance(f, (A.Implies, A.Until)):
        out.update(node_paths(f.lhs, f"{path}.lhs"))
        out.update(node_paths(f.rhs, f"{path}.rhs"))
    return out


# ---------------------------------------------------------------- brute-force reference


def agg_and(vals: list[float], sem: str, nu: float = 5.0, tau: float = 10.0) -> float:
    if sem == "classical":
        return min(vals)
    if sem == "lse":
        m = min(vals)
        return m - math.log(sum(math.exp(-tau * (v - m)) for v in vals)) / tau
    rmin = min(vals)  # sound: the three branches of §3.1, written independently of the engine
    if rmin == 0:
        return 0.0
    rt = [(v - rmin) / rmin for v in vals]
    if rmin > 0:
        logits, eff = [-nu * g for g in rt], list(vals)
    else:
        logits, eff = [nu * g for g in rt], [rmin * math.exp(g) for g in rt]
    mx = max(logits)
    w = [math.exp(lg - mx) for lg in logits]
    return sum(wi * ei for wi, ei in zip(w, eff, strict=True)) / sum(w)


def agg_or(vals: list[float], sem: str, nu: float = 5.0, tau: float = 10.0) -> float:
    return -agg_and([-v for v in vals], sem, nu, tau)


def eval_expr(e: A.Expr, sig: dict[str, np.ndarray], t: int):
    if isinstance(e, A.Num):
        return e.value
    if isinstance(e, A.VecConst):
        return np.asarray(e.values, dtype=np.float64)
    if isinstance(e, A.Signal):
        v = sig[e.name][t]
        return float(v[0]) if e.dim == 1 else np.asarray(v, dtype=np.float64)
    if isinstance(e, A.Index):
        return float(eval_expr(e.expr, sig, t)[e.index])
    if isinstance(e, A.Neg):
        return -eval_expr(e.expr, sig, t)
    if isinstance(e, A.Vec):
        return np.asarray([eval_expr(i, sig, t) for i in e.items], dtype=np.float64)
    if isinstance(e, A.BinOp):
        a, b = eval_expr(e.lhs, sig, t), eval_expr(e.rhs, sig, t)
        return {"+": lambda: a + b, "-": lambda: a - b, "*": lambda: a * b, "/": lambda: a / b,
                "^": lambda: np.power(a, b)}[e.op]()
    if isinstance(e, A.Call):
        args = [eval_expr(i, sig, t) for i in e.args]
        if e.fn == "abs":
            return np.abs(args[0])
        if e.fn == "sqrt":
            return math.sqrt(max(args[0], 0.0))
        if e.fn == "norm":
            return float(np.linalg.norm(args[0]))
        if e.fn == "dot":
            return float(np.dot(args[0], args[1]))
        red = min if e.fn == "min" else max
        return float(red(args[0])) if len(args) == 1 else float(red(args))
    raise TypeError(type(e))


def _flat(f: A.And | A.Or) -> list[A.Formula]:
    out: list[A.Formula] = []
    for c in f.children:
        out += _flat(c) if type(c) is type(f) else [c]
    return out


def rho(f: A.Formula, sig: dict[str, np.ndarray], t: int, sem: str, strict: bool = False,
        nu: float = 5.0, tau: float = 10.0) -> float:
    """Robustness of ``f`` at time ``t`` of one signal (arrays (T+1, d)), by brute force."""

    def r(g: A.Formula, tt: int) -> float:
        return rho(g, sig, tt, sem, strict, nu, tau)

    def AND(v: list[float]) -> float:
        return agg_and(v, sem, nu, tau)

    def OR(v: list[float]) -> float:
        return agg_or(v, sem, nu, tau)

    if isinstance(f, A.Predicate):
        return float(eval_expr(f.mu, sig, t))
    if isinstance(f, A.InRegion):
        p = np.atleast_1d(np.asarray(eval_expr(f.expr, sig, t), dtype=np.float64))
        reg = f.region
        if isinstance(reg, A.Box):
            margins = [float(p[i] - lo) for i, lo in enumerate(reg.lo)]
            v = AND(margins + [float(hi - p[i]) for i, hi in enumerate(reg.hi)])
        else:
            v = reg.radius - float(np.linalg.norm(p - np.asarray(reg.center)))
        return -v if f.negated else v
    if isinstance(f, A.BoolConst):
        return 1e6 if f.value else -1e6
    if isinstance(f, A.Not):
        return -r(f.child, t)
    if isinstance(f, A.And):
        return AND([r(c, t) for c in _flat(f)])
    if isinstance(f, A.Or):
        return OR([r(c, t) for c in _flat(f)])
    if isinstance(f, A.Implies):
        return OR([-r(f.lhs, t), r(f.rhs, t)])
    if isinstance(f, A.Eventually):
        return OR([r(f.child, t + k) for k in range(f.a, f.b + 1)])
    if isinstance(f, A.Always):
        return AND([r(f.child, t + k) for k in range(f.a, f.b + 1)])
    if isinstance(f, A.Until):
        pairs = []
        for k in range(f.a, f.b + 1):
            js = range(k) if strict else range(k + 1)
            psi = r(f.rhs, t + k)
            pairs.append(AND([psi, AND([r(f.lhs, t + j) for j in js])]) if js else AND([psi]))
        return OR(pairs)
    raise TypeError(type(f))


def ref_trace(f: A.Formula, sig: dict[str, np.ndarray], sem: str, strict: bool = False,
              nu: float = 5.0, tau: float = 10.0) -> np.ndarray:
    """The valid-mode trace t = 0 .. T - hrz(f) of one signal."""
    T1 = len(next(iter(sig.values())))
    return np.array([rho(f, sig, t, sem, strict, nu, tau) for t in range(T1 - A.horizon(f))])


# ---------------------------------------------------------------- hypothesis strategies

consts = st.sampled_from(GRID)


ATOM_KINDS = ("ge", "le", "affine", "abs", "index", "norm", "dot", "minmax", "sqrt", "box", "ball")


@st.composite
def atoms(draw, monotone: bool = False, regions: bool = True, kinds: tuple[str, ...] = ATOM_KINDS) -> A.Formula:
    """Random atomic formulas; ``monotone``: only ``s >= c`` (robustness increasing in the signals)."""
    c = draw(consts)
    if monotone:
        return ge(draw(st.sampled_from([X, Y, A.Index(P, 0), A.Index(P, 1)])), c)
    k = draw(st.sampled_from([k for k in kinds if regions or k not in ("box", "ball")]))
    s = draw(st.sampled_from([X, Y]))
    if k == "ge":
        return ge(s, c)
    if k == "le":
        return le(s, c)
    if k == "affine":
        a, b = draw(consts), draw(consts)
        return ge(A.BinOp("+", A.BinOp("*", num(a), X), A.BinOp("*", Y, num(b))), c)
    if k == "abs":
        return le(A.Call("abs", (A.BinOp("-", s, num(draw(consts))),)), abs(c))
    if k == "index":
        return ge(A.Index(P, draw(st.integers(0, 1))), c)
    if k == "norm":
        return ge(A.Call("norm", (A.BinOp("-", P, A.VecConst((draw(consts), draw(consts)))),)), abs(c))
    if k == "dot":
        return le(A.Call("dot", (P, A.Vec((num(draw(consts)), Y)))), c)
    if k == "minmax":
        return ge(A.Call(draw(st.sampled_from(["min", "max"])), (X, A.Index(P, 1))), c)
    if k == "sqrt":
        return ge(A.Call("sqrt", (A.BinOp("+", A.BinOp("^", X, num(2)), A.BinOp("*", Y, Y)),)), abs(c))
    lo = (draw(consts), draw(consts))
    neg = draw(st.booleans())
    if k == "box":
        w = (draw(st.sampled_from([0.5, 1.0, 2.0])), draw(st.sampled_from([0.5, 1.0, 2.0])))
        box = A.Box("b", lo, (lo[0] + w[0], lo[1] + w[1]))
        return A.InRegion(P, box, negated=neg)
    return A.InRegion(P, A.Ball("o", lo, draw(st.sampled_from([0.5, 1.0]))), negated=neg)


ALL_OPS = ("not", "and", "or", "implies", "F", "G", "U")
MONO_OPS = ("and", "or", "F", "G", "U")


@st.composite
def formulas(draw, depth: int = 3, ops: tuple[str, ...] = ALL_OPS, monotone: bool = False,
             regions: bool = True, consts_ok: bool = False, top: bool = True,
             kinds: tuple[str, ...] = ATOM_KINDS) -> A.Formula:
    """Random formulas of depth <= ``depth`` (the root is an operator) with intervals inside [0, 4]."""
    if depth == 0 or (not top and draw(st.integers(0, 3)) == 0):
        if consts_ok and draw(st.integers(0, 9)) == 0:
            return A.BoolConst(draw(st.booleans()))
        return draw(atoms(monotone=monotone, regions=regions, kinds=kinds))

    def sub() -> A.Formula:
        return draw(formulas(depth - 1, ops, monotone, regions, consts_ok, top=False, kinds=kinds))

    op = draw(st.sampled_from(ops))
    a = draw(st.integers(0, 2))
    b = a + draw(st.integers(0, 2))
    if op == "not":
        return A.Not(sub())
    if op in ("and", "or"):
        kids = tuple(sub() for _ in range(draw(st.integers(2, 3))))
        return A.And(kids) if op == "and" else A.Or(kids)
    if op == "implies":
        return A.Implies(sub(), sub())
    if op == "F":
        return A.Eventually(a, b, sub())
    if op == "G":
        return A.Always(a, b, sub())
    return A.Until(a, b, sub(), sub())


@st.composite
def signal_arrays(draw, T1: int, B: int = 1) -> dict[str, np.ndarray]:
    """Random x, y (B, T1, 1) and p (B, T1, 2): continuous, or on GRID (ties and exact zeros)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        make = lambda d: rng.choice(np.asarray(GRID), size=(B, T1, d))  # noqa: E731
    else:
        make = lambda d: rng.normal(0.25, 1.0, size=(B, T1, d))  # noqa: E731
    return {"x": make(1), "y": make(1), "p": make(2)}


def to_torch(sig: dict[str, np.ndarray], dtype=torch.float64, grad: bool = False) -> dict[str, torch.Tensor]:
    return {k: torch.tensor(v, dtype=dtype, requires_grad=grad) for k, v in sig.items()}


def row(sig: dict[str, np.ndarray], b: int) -> dict[str, np.ndarray]:
    return {k: v[b] for k, v in sig.items()}
