"""The STL abstract syntax tree: frozen dataclasses that remember where they came from.

Two families of nodes:

* **Expressions** (:class:`Expr`) are real-valued functions of the signals at one time step:
  scalars (``shape == 0``) or vectors (``shape == n``).
* **Formulas** (:class:`Formula`) are STL formulas. Their classical robustness at time ``t`` is

  ====================  ==================================================================
  ``Predicate(mu)``     ``mu(x_t)``  (``a >= b`` gives ``mu = a - b``; ``a <= b`` gives ``b - a``)
  ``InRegion``          box: ``min_i min(p_i - lo_i, hi_i - p_i)``; ball: ``r - ||p - c||``
                        (negated: the negation of that)
  ``Not(f)``            ``-rho(f, t)``
  ``And(f_1..f_m)``     ``min_i rho(f_i, t)``        (n-ary, flattened)
  ``Or(f_1..f_m)``      ``max_i rho(f_i, t)``
  ``Implies(f, g)``     ``max(-rho(f, t), rho(g, t))``
  ``Eventually[a,b] f`` ``max_{t' in [t+a, t+b]} rho(f, t')``
  ``Always[a,b] f``     ``min_{t' in [t+a, t+b]} rho(f, t')``
  ``Until[a,b](f, g)``  ``max_{k in [a,b]} min(rho(g, t+k), min_{j in [0,k]} rho(f, t+j))``
                        (non-strict; strict takes ``j in [0, k-1]``)
  ====================  ==================================================================

Interval bounds are whole steps here; seconds were converted by the parser. Every node carries a
:class:`Pos` (line, column, end column) so later stages can point at the source.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Pos:
    line: int = 0
    col: int = 0
    end_line: int = 0
    end_col: int = 0


NOPOS = Pos()


# ---------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Expr:
    pos: Pos = field(default=NOPOS, compare=False, kw_only=True)

    @property
    def shape(self) -> int:
        """0 for a scalar, n for a vector of length n."""
        raise NotImplementedError


@dataclass(frozen=True)
class Num(Expr):
    value: float

    @property
    def shape(self) -> int:
        return 0


@dataclass(frozen=True)
class VecConst(Expr):
    values: tuple[float, ...]

    @property
    def shape(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class Signal(Expr):
    """A robot signal; ``dim == 1`` signals are scalars."""

    name: str
    dim: int

    @property
    def shape(self) -> int:
        return 0 if self.dim == 1 else self.dim


@dataclass(frozen=True)
class Vec(Expr):
    items: tuple[Expr, ...]

    @property
    def shape(self) -> int:
        return len(self.items)


@dataclass(frozen=True)
class Index(Expr):
    expr: Expr
    index: int

    @property
    def shape(self) -> int:
        return 0


@dataclass(frozen=True)
class BinOp(Expr):
    op: str  # + - * / ^
    lhs: Expr
    rhs: Expr

    @property
    def shape(self) -> int:
        return max(self.lhs.shape, self.rhs.shape)


@dataclass(frozen=True)
class Neg(Expr):
    expr: Expr

    @property
    def shape(self) -> int:
        return self.expr.shape


@dataclass(frozen=True)
class Call(Expr):
    fn: str  # abs sqrt norm dot min max
    args: tuple[Expr, ...]

    @property
    def shape(self) -> int:
        return self.args[0].shape if self.fn == "abs" else 0


# ---------------------------------------------------------------- regions


@dataclass(frozen=True)
class Box:
    name: str
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    kind: str = "box"

    @property
    def dim(self) -> int:
        return len(self.lo)


@dataclass(frozen=True)
class Ball:
    name: str
    center: tuple[float, ...]
    radius: float
    kind: str = "ball"

    @property
    def dim(self) -> int:
        return len(self.center)


Region = Box | Ball


# ---------------------------------------------------------------- formulas


@dataclass(frozen=True)
class Formula:
    pos: Pos = field(default=NOPOS, compare=False, kw_only=True)


@dataclass(frozen=True)
class BoolConst(Formula):
    value: bool


@dataclass(frozen=True)
class Predicate(Formula):
    """``lhs op rhs`` with robustness ``mu`` (``mu >= 0`` iff satisfied, ``>`` vs ``>=`` only at 0)."""

    mu: Expr
    lhs: Expr
    op: str  # >= > <= <
    rhs: Expr


@dataclass(frozen=True)
class InRegion(Formula):
    expr: Expr
    region: Box | Ball
    negated: bool = False


@dataclass(frozen=True)
class Not(Formula):
    child: Formula


@dataclass(frozen=True)
class And(Formula):
    children: tuple[Formula, ...]


@dataclass(frozen=True)
class Or(Formula):
    children: tuple[Formula, ...]


@dataclass(frozen=True)
class Implies(Formula):
    lhs: Formula
    rhs: Formula


@dataclass(frozen=True)
class Eventually(Formula):
    a: int
    b: int
    child: Formula


@dataclass(frozen=True)
class Always(Formula):
    a: int
    b: int
    child: Formula


@dataclass(frozen=True)
class Until(Formula):
    a: int
    b: int
    lhs: Formula
    rhs: Formula


Temporal = Eventually | Always


def children(f: Formula) -> tuple[Formula, ...]:
    if isinstance(f, (And, Or)):
        return f.children
    if isinstance(f, (Not, Eventually, Always)):
        return (f.child,)
    if isinstance(f, (Implies, Until)):
        return (f.lhs, f.rhs)
    return ()


def horizon(f: Formula) -> int:
    """``hrz``: the number of steps after ``t`` that ``rho(f, t)`` reads (Dokhanchi et al. 2014)."""
    if isinstance(f, (Eventually, Always)):
        return f.b + horizon(f.child)
    if isinstance(f, Until):
        return f.b + max(horizon(f.lhs), horizon(f.rhs))
    return max((horizon(c) for c in children(f)), default=0)


def conjuncts(f: Formula) -> tuple[Formula, ...]:
    return f.children if isinstance(f, And) else (f,)


def make_and(parts: list[Formula] | tuple[Formula, ...], pos: Pos = NOPOS) -> Formula:
    """n-ary conjunction, flattened, with ``true`` dropped and ``false`` absorbing."""
    flat: list[Formula] = []
    for p in parts:
        for c in conjuncts(p):
            if isinstance(c, BoolConst):
                if not c.value:
                    return BoolConst(False, pos=c.pos)
                continue
            flat.append(c)
    if not flat:
        return BoolConst(True, pos=pos)
    return flat[0] if len(flat) == 1 else And(tuple(flat), pos=pos)


def make_or(parts: list[Formula] | tuple[Formula, ...], pos: Pos = NOPOS) -> Formula:
    flat: list[Formula] = []
    for p in parts:
        for c in (p.children if isinstance(p, Or) else (p,)):
            if isinstance(c, BoolConst):
                if c.value:
                    return BoolConst(True, pos=c.pos)
                continue
            flat.append(c)
    if not flat:
        return BoolConst(False, pos=pos)
    return flat[0] if len(flat) == 1 else Or(tuple(flat), pos=pos)


def signals_used(node: Formula | Expr) -> set[str]:
    """Names of all robot signals a formula or expression reads."""
    out: set[str] = set()

    def walk(n: object) -> None:
        if isinstance(n, Signal):
            out.add(n.name)
        elif isinstance(n, (Index, Neg)):
            walk(n.expr)
        elif isinstance(n, BinOp):
            walk(n.lhs)
            walk(n.rhs)
        elif isinstance(n, (Vec, Call)):
            for x in (n.items if isinstance(n, Vec) else n.args):
                walk(x)
        elif isinstance(n, Predicate):
            walk(n.mu)
        elif isinstance(n, InRegion):
            walk(n.expr)
        elif isinstance(n, Formula):
            for c in children(n):
                walk(c)

    walk(node)
    return out


def regions_used(f: Formula) -> dict[str, Box | Ball]:
    out: dict[str, Box | Ball] = {}

    def walk(n: Formula) -> None:
        if isinstance(n, InRegion):
            out.setdefault(n.region.name, n.region)
        for c in children(n):
            walk(c)

    walk(f)
    return out


def as_array(x: tuple[float, ...]) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)
