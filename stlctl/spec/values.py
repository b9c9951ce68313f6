"""Typing and constant folding of expressions, used by the parser.

Every helper takes already-built operands and either returns a new :mod:`stlctl.spec.ast` node
(folded to :class:`Num` / :class:`VecConst` when all operands are constant) or raises a
:class:`~stlctl.spec.errors.SpecError` that says what shape or kind was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from stlctl.spec.ast import (
    Ball,
    BinOp,
    Box,
    Call,
    Expr,
    Formula,
    Index,
    InRegion,
    Neg,
    Not,
    Num,
    Pos,
    Predicate,
    Signal,
    Vec,
    VecConst,
)
from stlctl.spec.errors import ShapeError, TypeMismatchError, UnitError


@dataclass(frozen=True)
class Quantity:
    """A duration in seconds (``2.5s``, ``300ms``); only valid as an interval bound or const."""

    seconds: float
    pos: Pos = field(default=Pos(), compare=False)


Value = Expr | Formula | Quantity | Box | Ball

FUNCTIONS = ("abs", "sqrt", "norm", "dot", "min", "max", "box", "ball")


def describe(v: object) -> str:
    if isinstance(v, Quantity):
        return "a duration"
    if isinstance(v, (Box, Ball)):
        return f"the region {v.name!r}" if v.name else "a region"
    if isinstance(v, Formula):
        return "a formula"
    if isinstance(v, Expr):
        return "a scalar" if v.shape == 0 else f"a {v.shape}-vector"
    return type(v).__name__


def need_number(v: Value, pos: Pos, what: str) -> Expr:
    if isinstance(v, Quantity):
        raise UnitError(f"{what}: a duration (s, ms) can only be an interval bound", pos,
                        "durations become steps via the robot's dt; write plain numbers for values")
    if not isinstance(v, Expr):
        raise TypeMismatchError(f"{what}: expected a number or vector, got {describe(v)}", pos)
    return v


def need_scalar(v: Value, pos: Pos, what: str) -> Expr:
    e = need_number(v, pos, what)
    if e.shape != 0:
        raise ShapeError(f"{what}: a {e.shape}-vector where a scalar is needed", pos,
                         "take a component (p.x, p[0]) or a scalar function (norm(p), dot(p, q))")
    return e


def is_const(e: Expr) -> bool:
    return isinstance(e, (Num, VecConst))


def const_values(e: Expr) -> tuple[float, ...]:
    return (e.value,) if isinstance(e, Num) else e.values  # type: ignore[union-attr]


def _real(v: object, pos: Pos) -> float:
    """A folded constant as a float; complex (``(-1) ^ 0.5``), inf and NaN results are refused here."""
    if isinstance(v, complex) or not math.isfinite(v):  # type: ignore[arg-type]
        what = "is not a real number" if isinstance(v, complex) else "overflows a 64-bit float"
        raise TypeMismatchError(f"this constant expression {what}", pos,
                                "every number in a spec must be real and finite")
    return float(v)  # type: ignore[arg-type]


def _fold(values: list[float] | tuple[float, ...], shape: int, pos: Pos) -> Expr:
    if shape == 0:
        return Num(_real(values[0], pos), pos=pos)
    return VecConst(tuple(_real(x, pos) for x in values), pos=pos)


def _duration_binop(op: str, a: Value, b: Value, pos: Pos) -> Quantity:
    """Arithmetic on durations, for interval bounds and consts: ``T + 0.5s``, ``2 * T``, ``T / 2``."""
    qa, qb = isinstance(a, Quantity), isinstance(b, Quantity)
    if op in "+-" and qa and qb:
        return Quantity(_real(a.seconds + b.seconds if op == "+" else a.seconds - b.seconds, pos), pos)
    other = b if qa else a
    if op in "+-":
        raise UnitError(f"cannot {'add' if op == '+' else 'subtract'} a duration and {describe(other)}", pos,
                        "write both in seconds (T + 1s) or both in steps")
    if op not in "*/" or (qa and qb) or (op == "/" and qb):
        raise UnitError(f"'{op}' cannot take {describe(a)} and {describe(b)}", pos,
                        "a duration can be added to another, or multiplied or divided by a constant number")
    if not isinstance(other, Num):
        raise UnitError(f"a duration can be multiplied or divided only by a constant number, not by "
                        f"{describe(other)}", pos, "interval bounds are fixed: use const values")
    q = a if qa else b
    if op == "/" and other.value == 0:
        raise TypeMismatchError("division of a duration by zero", pos)
    secs = q.seconds * other.value if op == "*" else q.seconds / other.value  # type: ignore[union-attr]
    return Quantity(_real(secs, pos), pos)


def binop(op: str, a: Value, b: Value, pos: Pos) -> Expr | Quantity:
    if isinstance(a, Quantity) or isinstance(b, Quantity):
        return _duration_binop(op, a, b, pos)
    x, y = need_number(a, pos, f"left of '{op}'"), need_number(b, pos, f"right of '{op}'")
    sx, sy = x.shape, y.shape
    if op in "+-" and sx != sy:
        n = max(sx, sy)
        hint = (f"no scalar is spread over a vector: write it as a {n}-vector ([a, ...]) or take a component (.x, [i])"
                if is_const(x if sx == 0 else y) else "")  # a free name as a scalar: parse.py says why
        raise ShapeError(f"cannot {'add' if op == '+' else 'subtract'} {describe(x)} and {describe(y)}", pos, hint)
    if op == "*" and sx and sy:
        raise ShapeError("cannot multiply two vectors", pos, "use dot(a, b) for the dot product")
    if op == "/" and sy:
        raise ShapeError(f"cannot divide by {describe(y)}", pos)
    if op == "^" and (sx or sy):
        raise ShapeError("'^' needs scalars", pos, "use dot(v, v) or norm(v)^2 for a vector")
    if op == "^" and not is_const(y):
        raise TypeMismatchError("the exponent must be a constant", pos)
    if is_const(x) and is_const(y):
        xs, ys = const_values(x), const_values(y)
        n = max(sx, sy)
        xs = xs * n if sx == 0 and n else xs
        ys = ys * n if sy == 0 and n else ys
        try:
            fn = {"+": lambda p, q: p + q, "-": lambda p, q: p - q, "*": lambda p, q: p * q,
                  "/": lambda p, q: p / q, "^": lambda p, q: p ** q}[op]
            return _fold([fn(p, q) for p, q in zip(xs, ys, strict=True)], n, pos)
        except OverflowError:
            raise TypeMismatchError("this constant expression overflows a 64-bit float", pos,
                                    "every number in a spec must be real and finite") from None
        except (ZeroDivisionError, ValueError) as exc:
            raise TypeMismatchError(f"cannot compute {op!r} on these constants ({exc})", pos) from None
    if op == "/" and is_const(y) and const_values(y)[0] == 0:  # inf or NaN at every sample, a crash in the CBF rows
        raise TypeMismatchError("division by zero: the divisor is the constant 0", pos)
    return BinOp(op, x, y, pos=pos)


def neg(a: Value, pos: Pos) -> Expr | Quantity:
    if isinstance(a, Quantity):
        return Quantity(-a.seconds, pos)
    x = need_number(a, pos, "'-'")
    if is_const(x):
        return _fold([-v for v in const_values(x)], x.shape, pos)
    return Neg(x, pos=pos)


def component(a: Value, index: int, pos: Pos, label: str) -> Expr:
    x = need_number(a, pos, f"component {label}")
    if x.shape == 0:
        name = x.name if isinstance(x, Signal) else "this expression"
        raise ShapeError(f"{name} is a scalar; it has no component {label}", pos)
    if not 0 <= index < x.shape:
        raise ShapeError(f"component {label} is out of range for {describe(x)}", pos,
                         f"valid indices are 0..{x.shape - 1}")
    if isinstance(x, VecConst):
        return Num(x.values[index], pos=pos)
    if isinstance(x, Vec):
        return x.items[index]
    return Index(x, index, pos=pos)


def vector(items: list[Value], pos: Pos) -> Expr:
    xs = [need_scalar(v, pos, "vector entry") for v in items]
    if all(is_const(x) for x in xs):
        return VecConst(tuple(x.value for x in xs), pos=pos)  # type: ignore[attr-defined]
    return Vec(tuple(xs), pos=pos)


def call(fn: str, args: list[Value], pos: Pos, name: str = "") -> Expr | Box | Ball:
    if fn in ("box", "ball"):
        return region(fn, args, pos, name)
    xs = [need_number(v, pos, f"argument of {fn}()") for v in args]
    want = {"abs": 1, "sqrt": 1, "norm": 1, "dot": 2}
    if fn in want and len(xs) != want[fn]:
        raise TypeMismatchError(f"{fn}() takes {want[fn]} argument(s), got {len(xs)}", pos)
    if fn == "sqrt" and xs[0].shape:
        raise ShapeError("sqrt() needs a scalar", pos, "use norm(v) for the length of a vector")
    if fn == "dot" and (xs[0].shape != xs[1].shape or xs[0].shape == 0):
        raise ShapeError(f"dot() needs two vectors of the same length, got {describe(xs[0])} and "
                         f"{describe(xs[1])}", pos)
    if fn in ("min", "max") and len(xs) > 1 and any(x.shape for x in xs):
        raise ShapeError(f"{fn}() of several arguments needs scalars", pos,
                         f"{fn}(v) of one vector takes its {fn}imum component")
    if all(is_const(x) for x in xs):
        vals = [const_values(x) for x in xs]
        if fn == "abs":
            return _fold([abs(v) for v in vals[0]], xs[0].shape, pos)
        if fn == "sqrt":
            if vals[0][0] < 0:
                raise TypeMismatchError("sqrt() of a negative constant", pos)
            return Num(math.sqrt(vals[0][0]), pos=pos)
        if fn == "norm":
            return _fold([math.hypot(*vals[0])], 0, pos)
        if fn == "dot":
            return _fold([sum(p * q for p, q in zip(vals[0], vals[1], strict=True))], 0, pos)
        flat = [v for vs in vals for v in vs]
        return Num(min(flat) if fn == "min" else max(flat), pos=pos)
    return Call(fn, tuple(xs), pos=pos)


def region(fn: str, args: list[Value], pos: Pos, name: str) -> Box | Ball:
    if len(args) != 2:
        sig = "box(lower_corner, upper_corner)" if fn == "box" else "ball(centre, radius)"
        raise TypeMismatchError(f"{fn}() takes 2 arguments: {sig}", pos)
    xs = [need_number(v, pos, f"argument of {fn}()") for v in args]
    if not all(is_const(x) for x in xs):
        raise TypeMismatchError(f"{fn}() needs constant arguments", pos, "regions are fixed in space")
    if fn == "box":
        lo, hi = const_values(xs[0]), const_values(xs[1])
        if len(lo) != len(hi):
            raise ShapeError(f"box corners differ in length ({len(lo)} and {len(hi)})", pos)
        bad = [i for i in range(len(lo)) if lo[i] > hi[i]]
        if bad:
            raise ShapeError(f"box lower corner exceeds the upper one in component {bad[0]} "
                             f"({lo[bad[0]]} > {hi[bad[0]]})", pos)
        return Box(name, tuple(lo), tuple(hi))
    if xs[1].shape != 0:
        raise ShapeError("ball radius must be a scalar", pos)
    radius = xs[1].value  # type: ignore[attr-defined]
    if radius <= 0:
        raise ShapeError(f"ball radius must be positive, got {radius}", pos)
    return Ball(name, const_values(xs[0]), float(radius))


FLIPPED = {">=": "<", ">": "<=", "<=": ">", "<": ">="}


def safety_atoms(f: Formula) -> list[Predicate | InRegion] | None:
    """``f`` as atoms whose conjunction it is, for the safety filter's rows; None when it is no atom.

    ``not (a >= b)`` is ``a < b`` and ``not (p in r)`` is ``p not in r`` (the same robustness and verdict);
    ``abs(E) <= c`` is ``E <= c and -E <= c``, ``max(a, b) <= c`` is ``a <= c and b <= c`` and ``min(a, b) >= c``
    is ``a >= c and b >= c`` (the robustness is the smallest of theirs in each case).
    """
    if isinstance(f, Not) and isinstance(f.child, (Predicate, InRegion)):
        g = f.child
        f = replace(g, negated=not g.negated) if isinstance(g, InRegion) else _compare(g.lhs, FLIPPED[g.op], g.rhs, g)
    if not isinstance(f, (Predicate, InRegion)):
        return None
    if isinstance(f, InRegion):
        return [f]
    left = f.op in ("<=", "<")  # which side must stay small
    small, big = (f.lhs, f.rhs) if left else (f.rhs, f.lhs)
    split_small = isinstance(small, Call) and small.fn in ("abs", "max")
    if not (split_small or (isinstance(big, Call) and big.fn == "min")):
        return [f]
    parts, keep = (_parts(small), big) if split_small else (_parts(big), small)  # type: ignore[arg-type]
    out: list[Predicate | InRegion] = []
    for x in parts:  # each part takes the place of the call, on its side of the comparison
        lhs, rhs = (x, keep) if left == split_small else (keep, x)
        out += safety_atoms(_compare(lhs, f.op, rhs, f)) or []
    return out


def _parts(call: Call) -> list[Expr]:
    """``abs(E)`` -> ``E, -E``; ``max``/``min`` of scalars -> the scalars, of one vector -> its components."""
    if call.fn == "abs":
        return [call.args[0], neg(call.args[0], call.pos)]
    if len(call.args) == 1 and call.args[0].shape:
        v = call.args[0]
        return [component(v, i, call.pos, f"[{i}]") for i in range(v.shape)]
    return list(call.args)


def _compare(lhs: Expr, op: str, rhs: Expr, like: Predicate) -> Predicate:
    """``lhs op rhs`` with ``mu`` built as the parser builds it, at ``like``'s position."""
    mu = binop("-", lhs, rhs, like.pos) if op in (">=", ">") else binop("-", rhs, lhs, like.pos)
    return replace(like, lhs=lhs, op=op, rhs=rhs, mu=mu)
