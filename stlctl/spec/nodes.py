"""The node classes of the STL AST: frozen dataclasses that remember where they came from.

:mod:`stlctl.spec.ast` documents their meaning and re-exports them with the functions that walk
them; import them from there.
"""

from __future__ import annotations

from dataclasses import dataclass, field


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

    def __post_init__(self) -> None:
        # Stored, not recomputed: a chain of operators would otherwise recurse its whole depth
        # (and a 'let'-shared DAG would take exponential time) on every access.
        object.__setattr__(self, "_shape", max(self.lhs.shape, self.rhs.shape))

    @property
    def shape(self) -> int:
        return self._shape  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Neg(Expr):
    expr: Expr

    def __post_init__(self) -> None:
        object.__setattr__(self, "_shape", self.expr.shape)  # stored, as in BinOp

    @property
    def shape(self) -> int:
        return self._shape  # type: ignore[attr-defined]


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
