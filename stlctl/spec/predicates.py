"""Predicate robustness in torch: AST expressions and regions compiled to small closures.

An expression compiles once into a closure ``fn(env, n)`` that returns its value on the first ``n``
samples: a tensor ``(B, n)`` for a scalar or ``(B, n, k)`` for a vector (or a Python float when the
expression is a constant, which torch broadcasts at any dtype and device). Constant subexpressions
are folded at compile time. Vector constants live in :class:`Const` buffers.

Arithmetic is plain: ``+ - * / ^``, unary minus, ``x[i]``, ``[a, b, c]``, and the calls

* ``abs(x)`` (elementwise), ``sqrt(x)``, ``norm(v)``, ``dot(u, v)``,
* ``min(a, b, ...)`` / ``max(a, b, ...)`` of scalars, or ``min(v)`` / ``max(v)`` over a vector's
  components: exact ``torch.amin/amax`` in *every* semantics (ties split the gradient).

``sqrt`` and ``norm`` are NaN-safe: ``sqrt(x) = sqrt(max(x, 0))`` with gradient 0 for ``x <= 0``
(instead of ``inf`` at 0), so ``norm(p - c)`` has a finite gradient where ``p == c``.
Regions: ``p in box(lo, hi)`` is ONE conjunction (the semantics' AND) over the 2k face margins
``p_i - lo_i`` and ``hi_i - p_i``; ``p in ball(c, r)`` is ``r - ||p - c||``. ``not in`` negates.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from stlctl.spec import ast


class Env:
    """Per-call evaluation state: prepared signals ``name -> (B, T1[, d])``, sizes, trace record."""

    __slots__ = ("sig", "B", "T1", "dtype", "device", "rec")

    def __init__(self, sig: dict[str, Tensor], B: int, T1: int, dtype: torch.dtype,
                 device: torch.device, rec: dict[str, Tensor] | None) -> None:
        self.sig, self.B, self.T1, self.dtype, self.device, self.rec = sig, B, T1, dtype, device, rec


class Const(nn.Module):
    """A constant vector as a buffer (follows ``.to()``), with exact copies for other dtypes/devices.

    The inputs decide dtype and device: when they differ from the buffer's, a copy made from the
    original Python floats (not from a rounded buffer) is cached and used.
    """

    def __init__(self, values: tuple[float, ...]) -> None:
        super().__init__()
        self.values = tuple(float(v) for v in values)
        self.register_buffer("value", torch.tensor(self.values))
        self._cache: dict[tuple[torch.dtype, torch.device], Tensor] = {}

    def get(self, env: Env) -> Tensor:
        v = self.value
        if v.dtype == env.dtype and v.device == env.device:
            return v
        key = (env.dtype, env.device)
        c = self._cache.get(key)
        if c is None:
            c = self._cache[key] = torch.tensor(self.values, dtype=env.dtype, device=env.device)
        return c


def safe_sqrt(x: Tensor) -> Tensor:
    """``sqrt(max(x, 0))`` whose gradient is 0 (not inf or NaN) where ``x <= 0``."""
    pos = x > 0
    return torch.where(pos, torch.sqrt(torch.where(pos, x, torch.ones_like(x))), torch.zeros_like(x))


def safe_norm(v: Tensor) -> Tensor:
    """Euclidean norm over the last dim with a finite (zero) gradient at ``v == 0``."""
    return safe_sqrt((v * v).sum(-1))


def where(node: object) -> str:
    pos = getattr(node, "pos", None)
    return f" (line {pos.line}, column {pos.col})" if pos is not None and pos.line else ""


Fn = Callable[[Env, int], "Tensor | float"]


@dataclass
class _C:
    """A compiled expression: closure, shape (0 = scalar, k = vector), folded value if constant."""

    fn: Fn
    shape: int
    const: float | tuple[float, ...] | None = None


def _const(value: float | tuple[float, ...], consts: list[Const]) -> _C:
    if isinstance(value, tuple):
        c = Const(value)
        consts.append(c)
        return _C(lambda env, n: c.get(env), len(value), value)
    v = float(value)
    return _C(lambda env, n: v, 0, v)


def _fold(fn: Callable, *vals: float | tuple[float, ...]) -> float | tuple[float, ...]:
    out = fn(*(np.asarray(v, dtype=np.float64) for v in vals))
    out = np.asarray(out, dtype=np.float64)
    return float(out) if out.ndim == 0 else tuple(float(x) for x in out)


def _lift(c: _C) -> Fn:
    """A scalar tensor operand next to a vector gets a trailing axis: (B, n) -> (B, n, 1)."""
    f = c.fn
    return lambda env, n: f(env, n).unsqueeze(-1)


def _pow(x, p):
    if isinstance(p, float) and p == 0.5:
        return safe_sqrt(x)
    return torch.pow(x, p) if isinstance(x, Tensor) or isinstance(p, Tensor) else x**p


_BIN = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv, "^": _pow}
_NP_BIN = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv, "^": operator.pow}


def compile_expr(e: ast.Expr, consts: list[Const]) -> _C:
    """Compile an expression; vector constants are appended to ``consts`` (to register as buffers)."""
    if isinstance(e, ast.Num):
        return _const(float(e.value), consts)
    if isinstance(e, ast.VecConst):
        return _const(tuple(e.values), consts)
    if isinstance(e, ast.Signal):
        name = e.name
        return _C(lambda env, n: env.sig[name][:, :n], e.shape)
    if isinstance(e, ast.Neg):
        x = compile_expr(e.expr, consts)
        if x.const is not None:
            return _const(_fold(operator.neg, x.const), consts)
        f = x.fn
        return _C(lambda env, n: -f(env, n), x.shape)
    if isinstance(e, ast.Index):
        x = compile_expr(e.expr, consts)
        i = e.index
        if x.shape == 0 or not -x.shape <= i < x.shape:
            raise ValueError(f"index {i} out of range for an expression of length {x.shape}{where(e)}")
        if x.const is not None:
            return _const(float(x.const[i]), consts)
        f = x.fn
        return _C(lambda env, n: f(env, n)[..., i], 0)
    if isinstance(e, ast.BinOp):
        return _binop(e, compile_expr(e.lhs, consts), compile_expr(e.rhs, consts), consts)
    if isinstance(e, ast.Vec):
        return _vec(e, [compile_expr(x, consts) for x in e.items], consts)
    if isinstance(e, ast.Call):
        return _call(e, [compile_expr(x, consts) for x in e.args], consts)
    raise TypeError(f"not an expression node: {type(e).__name__}")


def _binop(e: ast.BinOp, l: _C, r: _C, consts: list[Const]) -> _C:
    if e.op not in _BIN:
        raise ValueError(f"unknown operator {e.op!r}{where(e)}")
    if l.shape and r.shape and l.shape != r.shape:
        raise ValueError(f"vector lengths differ in {e.op!r}: {l.shape} and {r.shape}{where(e)}")
    shape = max(l.shape, r.shape)
    if l.const is not None and r.const is not None:
        return _const(_fold(_NP_BIN[e.op], l.const, r.const), consts)
    op = _BIN[e.op]
    lf = _lift(l) if (l.shape == 0 and r.shape and l.const is None) else l.fn
    rf = _lift(r) if (r.shape == 0 and l.shape and r.const is None) else r.fn
    if isinstance(l.const, float):
        lv = l.const
        return _C(lambda env, n: op(lv, rf(env, n)), shape)
    if isinstance(r.const, float):
        rv = r.const
        return _C(lambda env, n: op(lf(env, n), rv), shape)
    return _C(lambda env, n: op(lf(env, n), rf(env, n)), shape)


def _vec(e: ast.Vec, items: list[_C], consts: list[Const]) -> _C:
    if not items or any(x.shape for x in items):
        raise ValueError(f"a vector literal needs one or more scalar items{where(e)}")
    if all(x.const is not None for x in items):
        return _const(tuple(float(x.const) for x in items), consts)  # type: ignore[arg-type]
    fns = [x.fn for x in items]

    def fn(env: Env, n: int) -> Tensor:
        vals = [f(env, n) for f in fns]
        ref = next(v for v in vals if isinstance(v, Tensor))
        return torch.stack([v if isinstance(v, Tensor) else torch.full_like(ref, v) for v in vals], -1)

    return _C(fn, len(items))


def _call(e: ast.Call, args: list[_C], consts: list[Const]) -> _C:
    fn_name, shapes = e.fn, [a.shape for a in args]

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise ValueError(f"{fn_name}() {what}{where(e)}")

    if fn_name == "abs":
        need(len(args) == 1, "takes one argument")
        impl, shape = torch.abs, shapes[0]
    elif fn_name == "sqrt":
        need(len(args) == 1 and shapes[0] == 0, "takes one scalar argument")
        impl, shape = safe_sqrt, 0
    elif fn_name == "norm":
        need(len(args) == 1, "takes one argument")
        impl, shape = (safe_norm if shapes[0] else torch.abs), 0
    elif fn_name == "dot":
        need(len(args) == 2 and shapes[0] > 0 and shapes[0] == shapes[1], "takes two vectors of one length")
        impl, shape = (lambda u, v: (u * v).sum(-1)), 0
    elif fn_name in ("min", "max"):
        red = torch.amin if fn_name == "min" else torch.amax
        if len(args) == 1:  # min(v): v's smallest component; min(x) of a scalar is x (as the builder folds it)
            impl = (lambda v: red(v, dim=-1)) if shapes[0] else (lambda v: v)  # noqa: E731
        else:
            need(all(s == 0 for s in shapes), "of several arguments needs scalars")
            impl = lambda *xs: red(torch.stack(torch.broadcast_tensors(*xs), -1), dim=-1)  # noqa: E731
        shape = 0
    else:
        raise ValueError(f"unknown function {fn_name!r}{where(e)}")
    if all(a.const is not None for a in args):
        vals = [torch.tensor(a.const, dtype=torch.float64) for a in args]
        out = impl(*vals)
        return _const(float(out) if out.ndim == 0 else tuple(out.tolist()), consts)
    fns = [a.fn for a in args]

    def as_tensor(v, env: Env):
        return v if isinstance(v, Tensor) else torch.tensor(v, dtype=env.dtype, device=env.device)

    if len(fns) == 1:
        f0 = fns[0]
        return _C(lambda env, n: impl(f0(env, n)), shape)
    return _C(lambda env, n: impl(*(as_tensor(f(env, n), env) for f in fns)), shape)


def _trace(c: _C) -> Fn:
    """Make a scalar expression return a full (B, n) trace even when it is constant."""
    if c.const is not None:
        v = float(c.const)  # type: ignore[arg-type]
        return lambda env, n: torch.full((env.B, n), v, dtype=env.dtype, device=env.device)
    return c.fn


def compile_predicate(p: ast.Predicate, consts: list[Const]) -> Fn:
    """``mu(x_t)`` as a (B, n) trace."""
    mu = compile_expr(p.mu, consts)
    if mu.shape:
        raise ValueError(f"a comparison needs scalar sides, got a vector of length {mu.shape}{where(p)}")
    return _trace(mu)


def compile_region(f: ast.InRegion, consts: list[Const], and_: Callable[[Tensor], Tensor]) -> Fn:
    """Robustness of ``expr in region`` (or ``not in``) as a (B, n) trace; ``and_`` is the semantics' AND."""
    x = compile_expr(f.expr, consts)
    reg = f.region
    k = x.shape or 1
    if k != reg.dim:
        raise ValueError(f"region {reg.name!r} has dimension {reg.dim}, the point has {k}{where(f)}")
    xf = _lift(x) if (x.shape == 0 and x.const is None) else x.fn
    sign = -1.0 if f.negated else 1.0
    if isinstance(reg, ast.Box):
        if any(lo > hi for lo, hi in zip(reg.lo, reg.hi, strict=True)):
            raise ValueError(f"box {reg.name!r} has a lower corner above its upper corner{where(f)}")
        lo, hi = Const(tuple(reg.lo)), Const(tuple(reg.hi))
        consts += [lo, hi]

        def box(env: Env, n: int) -> Tensor:
            p = _expand(xf(env, n), env, n, k)
            r = and_(torch.cat((p - lo.get(env), hi.get(env) - p), -1))
            return r if sign > 0 else -r

        return box
    center, radius = Const(tuple(reg.center)), float(reg.radius)
    if not (radius >= 0 and math.isfinite(radius)):
        raise ValueError(f"ball {reg.name!r} needs a finite radius >= 0{where(f)}")
    consts.append(center)

    def ball(env: Env, n: int) -> Tensor:
        d = safe_norm(_expand(xf(env, n), env, n, k) - center.get(env))
        return (radius - d) if sign > 0 else (d - radius)

    return ball


def _expand(p: Tensor | float, env: Env, n: int, k: int) -> Tensor:
    """A constant point (buffer (k,) or float) broadcast to (B, n, k); tensors pass through."""
    if isinstance(p, Tensor) and p.ndim == 3:
        return p
    t = p if isinstance(p, Tensor) else torch.tensor([p], dtype=env.dtype, device=env.device)
    return t.expand(env.B, n, k)
