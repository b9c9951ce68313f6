"""Classical robustness of one trace in plain numpy: ``stlctl monitor`` without importing torch.

The torch engine (:mod:`stlctl.spec.robustness`) is the reference and what training uses; this is
a second evaluator for the one case that must start fast: the classical (min/max) robustness of
one recorded trace. Same conventions: every node's valid-mode trace ``rho(phi, t)`` for
``t = 0 .. T - hrz(phi)`` (never padded), n-ary nodes crop to the shortest child, ``true`` /
``false`` are ``+-1e6``, ``sqrt(x)`` and ``x ^ 0.5`` are 0 where ``x < 0``, non-strict Until unless
``strict_until``. ``tests/test_api.py`` checks it against the engine on the example specs and
random formulas.

>>> from stlctl.spec import parse_spec
>>> f = parse_spec("task = F[0, 2] (x >= 1) and G[0, 2] (y <= 0)").formula
>>> robustness(f, {"x": np.array([0.0, 2.0, 0.0]), "y": np.array([-1.0, -0.5, -2.0])})
0.5
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from stlctl.spec import ast

TRUE_VALUE = 1e6


def robustness(formula: ast.Formula, signals: dict[str, np.ndarray], strict_until: bool = False,
               length: int | None = None) -> float:
    """``rho(formula, 0)`` on one trace; ``signals[name]`` is ``(T+1,)`` or ``(T+1, d)``.

    ``length`` (T+1) is needed only when the formula reads no signal (``task = true``)."""
    return float(_Eval(signals, strict_until, length).ev(formula)[0])


def trace(formula: ast.Formula, signals: dict[str, np.ndarray], strict_until: bool = False) -> np.ndarray:
    """``rho(formula, t)`` for ``t = 0 .. T - hrz``."""
    return _Eval(signals, strict_until).ev(formula)


class _Eval:
    def __init__(self, signals: dict[str, np.ndarray], strict_until: bool, length: int | None = None) -> None:
        self.sig = {k: np.asarray(v, dtype=np.float64) for k, v in signals.items()}
        self.sig = {k: (v[:, 0] if v.ndim == 2 and v.shape[1] == 1 else v) for k, v in self.sig.items()}
        self.T1 = next(iter(self.sig.values())).shape[0] if self.sig else (length or 1)
        self.strict = strict_until

    # ------------------------------------------------------------ expressions
    # A value is ``(array (rows, k), is_vector)``: rows = T+1 for a trace, 1 for a constant; a scalar
    # has k = 1 and is_vector False, so numpy broadcasting does what the engine's lifting does.
    def ex(self, e: ast.Expr) -> tuple[np.ndarray, bool]:
        if isinstance(e, ast.Num):
            return np.array([[float(e.value)]]), False
        if isinstance(e, ast.VecConst):
            return np.asarray([e.values], dtype=np.float64), True
        if isinstance(e, ast.Signal):
            v = self.sig[e.name]
            return (v[:, None], False) if v.ndim == 1 else (v, True)
        if isinstance(e, ast.Neg):
            a, vec = self.ex(e.expr)
            return -a, vec
        if isinstance(e, ast.Index):
            a, _ = self.ex(e.expr)
            return a[:, [e.index]], False
        if isinstance(e, ast.BinOp):
            (a, va), (b, vb) = self.ex(e.lhs), self.ex(e.rhs)
            if e.op == "^" and isinstance(e.rhs, ast.Num) and e.rhs.value == 0.5:  # the engine's x^0.5 is
                return np.sqrt(np.maximum(a, 0.0)), va                             # sqrt(x), 0 below 0
            op = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "^": np.power}[e.op]
            return op(a, b), va or vb
        if isinstance(e, ast.Vec):
            items = [self.ex(x)[0] for x in e.items]
            rows = max(a.shape[0] for a in items)
            return np.hstack([np.broadcast_to(a, (rows, 1)) for a in items]), True
        if isinstance(e, ast.Call):
            return self._call(e.fn, [self.ex(x) for x in e.args])
        raise TypeError(f"not an expression node: {type(e).__name__}")

    @staticmethod
    def _call(fn: str, args: list[tuple[np.ndarray, bool]]) -> tuple[np.ndarray, bool]:
        a, vec = args[0]
        if fn == "abs":
            return np.abs(a), vec
        if fn == "sqrt":
            return np.sqrt(np.maximum(a, 0.0)), False
        if fn == "norm":
            return np.sqrt((a * a).sum(-1, keepdims=True)), False
        if fn == "dot":
            return (a * args[1][0]).sum(-1, keepdims=True), False
        red = np.min if fn == "min" else np.max
        if len(args) == 1:
            return red(a, axis=-1, keepdims=True), False
        return red(np.hstack(np.broadcast_arrays(*[x for x, _ in args])), axis=-1, keepdims=True), False

    # ------------------------------------------------------------ formulas: valid-mode traces
    def ev(self, f: ast.Formula) -> np.ndarray:
        if isinstance(f, ast.BoolConst):
            return np.full(self.T1, TRUE_VALUE if f.value else -TRUE_VALUE)
        if isinstance(f, ast.Predicate):
            return np.broadcast_to(self.ex(f.mu)[0][:, 0], (self.T1,)).copy()
        if isinstance(f, ast.InRegion):
            return self._region(f)
        if isinstance(f, ast.Not):
            return -self.ev(f.child)
        if isinstance(f, ast.And | ast.Or):
            parts = [self.ev(c) for c in f.children]
            n = min(len(p) for p in parts)
            stack = np.stack([p[:n] for p in parts])
            return stack.min(0) if isinstance(f, ast.And) else stack.max(0)
        if isinstance(f, ast.Implies):
            a, b = self.ev(f.lhs), self.ev(f.rhs)
            n = min(len(a), len(b))
            return np.maximum(-a[:n], b[:n])
        if isinstance(f, ast.Eventually | ast.Always):
            win = sliding_window_view(self.ev(f.child), f.b + 1)[:, f.a:]
            return win.max(1) if isinstance(f, ast.Eventually) else win.min(1)
        if isinstance(f, ast.Until):
            return self._until(f)
        raise TypeError(f"no robustness for {type(f).__name__}")

    def _region(self, f: ast.InRegion) -> np.ndarray:
        p = np.broadcast_to(self.ex(f.expr)[0], (self.T1, f.region.dim))
        if isinstance(f.region, ast.Box):
            r = np.minimum(p - np.asarray(f.region.lo), np.asarray(f.region.hi) - p).min(-1)
        else:
            r = f.region.radius - np.sqrt(((p - np.asarray(f.region.center)) ** 2).sum(-1))
        return -r if f.negated else r

    def _until(self, f: ast.Until) -> np.ndarray:
        lhs, rhs = self.ev(f.lhs), self.ev(f.rhs)
        n = min(len(lhs), len(rhs))
        L = sliding_window_view(lhs[:n], f.b + 1)
        R = sliding_window_view(rhs[:n], f.b + 1)
        hold = np.minimum.accumulate(L, axis=1)                 # hold[:, k] = min lhs[t .. t+k]
        if self.strict:                                         # lhs on [t, t+k): shift by one
            hold = np.hstack([np.full((len(L), 1), np.inf), hold[:, :-1]])
        return np.minimum(R, hold)[:, f.a:].max(1)
