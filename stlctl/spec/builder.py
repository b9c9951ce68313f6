"""The spec builder: a Lark transformer from the parse tree to a typed, position-carrying AST.

It resolves names, checks shapes, converts durations to steps and enforces the size limits:
intervals of at most :data:`MAX_BOUND` steps, formulas nested at most
:data:`~stlctl.spec.ast.MAX_NESTING` levels and at most :data:`MAX_NODES` nodes once ``let``
names are substituted. Statements are transformed in order, so a name is visible from the
statement after its definition on. Expression rules live in :mod:`stlctl.spec.terms`.
"""

from __future__ import annotations

import math
from typing import Any

from lark import Token, Tree, v_args

from stlctl.spec import values as V
from stlctl.spec.ast import (
    MAX_NESTING,
    Always,
    Ball,
    BoolConst,
    Box,
    Eventually,
    Expr,
    Formula,
    Implies,
    InRegion,
    Not,
    Num,
    Pos,
    Predicate,
    Until,
    expanded_size,
    make_and,
    make_or,
    too_deep,
    tree_stats,
)
from stlctl.spec.errors import IntervalError, NeedsDtError, RedefinitionError, SpecError, TypeMismatchError
from stlctl.spec.terms import TermRules, mpos, tpos

STEP_TOL = 1e-6  # relative tolerance when turning seconds into whole steps
MAX_BOUND = 10**9  # steps: the longest interval bound (a run this long would not fit in memory anyway)
MAX_NODES = 1_000_000  # nodes of a formula after substituting its 'let' names


def fmt_dt(dt: float) -> str:
    """``0.1666..`` -> ``1/6``; plain decimals otherwise."""
    from fractions import Fraction

    f = Fraction(dt).limit_denominator(1000)
    if f.denominator > 1 and abs(float(f) - dt) < 1e-9 and float(f) != round(dt, 6):
        return f"{f.numerator}/{f.denominator}"
    return f"{dt:g}"


class ParsedSpec:
    """What the builder collected: task, safety, constants, regions, free signals."""

    def __init__(self) -> None:
        self.task: Formula | None = None
        self.safety: Formula | None = None
        self.task_pos = Pos()
        self.safety_pos = Pos()
        self.consts: dict[str, Any] = {}
        self.regions: dict[str, Box | Ball] = {}
        self.free_signals: set[str] = set()


@v_args(meta=True)
class Builder(TermRules):
    """Spec text's parse tree -> :class:`ParsedSpec` (Lark callbacks for statements and formulas)."""

    def __init__(self, signals: dict[str, int] | None, dt: float | None,
                 signal_origin: str = "the robot's signals") -> None:
        super().__init__(visit_tokens=False)
        self.signals, self.dt, self.signal_origin = signals, dt, signal_origin
        self.env: dict[str, tuple[str, Any, Pos]] = {}
        self.defined_at: dict[str, Pos] = {}  # every const/region/let name of the file: its first definition
        self.out = ParsedSpec()
        self.angles: list[Pos] = []  # where each deg/rad literal is, to refuse one in an interval bound

    def transform(self, tree: Tree) -> Any:
        # Names defined anywhere in the file, so that a use above its definition (or inside it) is
        # reported as such instead of as an unknown name or, without a robot, a new free signal.
        for st in tree.children:
            if isinstance(st, Tree) and st.data in ("const_def", "region_def", "let_def"):
                self.defined_at.setdefault(str(st.children[0]), tpos(st.children[0]))
        return super().transform(tree)

    # ------------------------------------------------------------ statements
    def _define(self, tok: Token, kind: str, value: Any) -> None:
        name, pos = str(tok), tpos(tok)
        if name in self.env:
            first = self.env[name][2]
            raise RedefinitionError(f"{name!r} is already defined (line {first.line})", pos,
                                    "each const, region and let name can be defined once")
        if self.signals is not None and name in self.signals:
            if self.signal_origin == "the robot's signals":
                raise RedefinitionError(f"{name!r} is a signal of the robot and cannot be redefined", pos)
            raise RedefinitionError(f"{name!r} is one of {self.signal_origin}, so it cannot be redefined", pos,
                                    "rename one of them")  # a CSV column, not a robot's signal
        if name in V.FUNCTIONS or name in ("task", "safety"):
            raise RedefinitionError(f"{name!r} is a reserved word", pos)
        self.env[name] = (kind, value, pos)

    def const_def(self, meta: Any, ch: list[Any]) -> None:
        name, value = ch
        if isinstance(value, Expr) and not V.is_const(value):
            raise TypeMismatchError(f"const {name} needs a constant value", mpos(meta),
                                    "use 'let' to name an expression of signals")
        if not isinstance(value, (Expr, V.Quantity)):
            raise TypeMismatchError(f"const {name} must be a number, a vector or a duration, got "
                                    f"{V.describe(value)}", mpos(meta),
                                    "use 'region' for boxes and balls, 'let' for formulas")
        self._define(name, "const", value)
        self.out.consts[str(name)] = value

    def region_def(self, meta: Any, ch: list[Any]) -> None:
        name, value = ch
        if not isinstance(value, (Box, Ball)):
            raise TypeMismatchError(f"region {name} must be box(lo, hi) or ball(centre, radius), got "
                                    f"{V.describe(value)}", mpos(meta))
        value = type(value)(str(name), *[getattr(value, f) for f in
                                         (("lo", "hi") if isinstance(value, Box) else ("center", "radius"))])
        self._define(name, "region", value)
        self.out.regions[str(name)] = value

    def let_def(self, meta: Any, ch: list[Any]) -> None:
        self._define(ch[0], "let", ch[1])

    def task_def(self, meta: Any, ch: list[Any]) -> None:
        self.out.task, self.out.task_pos = self._top("task", ch[0], mpos(meta), self.out.task)

    def safety_def(self, meta: Any, ch: list[Any]) -> None:
        self.out.safety, self.out.safety_pos = self._top("safety", ch[0], mpos(meta), self.out.safety)

    def _top(self, what: str, value: Any, pos: Pos, old: Formula | None) -> tuple[Formula, Pos]:
        if old is not None:
            raise RedefinitionError(f"{what} is defined twice", pos, f"combine both parts with 'and' in one {what}")
        f = self._formula(value, pos, what)
        memo = tree_stats(f)  # one walk for both limits
        deep = too_deep(f, MAX_NESTING, memo)
        if deep is not None:
            raise SpecError(f"the {what} formula nests deeper than {MAX_NESTING} levels", deep.pos or pos,
                            "stlctl's nesting limit; split it with 'let' names or flatten chains of operators")
        size = expanded_size(f, memo)
        if size > MAX_NODES:
            raise SpecError(f"the {what} formula has {size:,} nodes once its 'let' names are substituted "
                            f"(at most {MAX_NODES:,})", pos, "each 'let' is copied where it is used")
        return f, pos

    def start(self, meta: Any, ch: list[Any]) -> ParsedSpec:
        return self.out

    # ------------------------------------------------------------ formulas
    def _formula(self, v: Any, pos: Pos, what: str) -> Formula:
        if isinstance(v, Formula):
            return v
        raise TypeMismatchError(f"{what} needs a formula, got {V.describe(v)}", getattr(v, "pos", pos) or pos,
                                "compare it with something, e.g. x >= 0, or test a region, e.g. p in goal")

    def implies(self, meta: Any, ch: list[Any]) -> Formula:
        pos, op = mpos(meta), str(ch[1])
        if op == "=>" and not isinstance(ch[2], Formula):  # `x => 1`: 'at least' spelt backwards
            raise TypeMismatchError("'=>' is implication (->), and its right side is no formula", tpos(ch[1]),
                                    "for 'greater than or equal' write '>='")
        return Implies(self._formula(ch[0], pos, f"'{op}'"), self._formula(ch[2], pos, f"'{op}'"), pos=pos)

    def disj(self, meta: Any, ch: list[Any]) -> Formula:
        pos = mpos(meta)
        return make_or([self._formula(c, pos, "'or'") for c in ch], pos=pos)

    def conj(self, meta: Any, ch: list[Any]) -> Formula:
        pos = mpos(meta)
        return make_and([self._formula(c, pos, "'and'") for c in ch], pos=pos)

    def negation(self, meta: Any, ch: list[Any]) -> Formula:
        pos = mpos(meta)
        f = self._formula(ch[1], pos, "'not'")
        if isinstance(f, BoolConst):
            return BoolConst(not f.value, pos=pos)
        return f.child if isinstance(f, Not) else Not(f, pos=pos)

    def eventually(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[1], mpos(meta)
        return Eventually(a, b, self._formula(ch[2], pos, f"'{ch[0]}'"), pos=pos)

    def always(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[1], mpos(meta)
        return Always(a, b, self._formula(ch[2], pos, f"'{ch[0]}'"), pos=pos)

    def until(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[2], mpos(meta)
        return Until(a, b, self._formula(ch[0], pos, "'U'"), self._formula(ch[3], pos, "'U'"), pos=pos)

    def interval(self, meta: Any, ch: list[Any]) -> tuple[int, int]:
        pos = mpos(meta)
        for a in self.angles:  # `F[0, 1rad]` would be 1 step: an angle folds to a plain number
            if (pos.line, pos.col) <= (a.line, a.col) and (a.end_line, a.end_col) <= (pos.end_line, pos.end_col):
                raise IntervalError("an interval bound cannot be an angle (deg, rad)", a,
                                    "bounds are steps (plain numbers) or durations (s, ms)")
        lo, hi = self._steps(ch[1], pos), self._steps(ch[3], pos)
        if lo > hi:
            raise IntervalError(f"the interval [{lo}, {hi}] (steps) is empty: its lower bound exceeds the upper",
                                pos, "write [a, b] with a <= b")
        return lo, hi

    def _steps(self, v: Any, pos: Pos) -> int:
        vpos = getattr(v, "pos", pos) or pos
        if isinstance(v, V.Quantity):
            if self.dt is None:
                raise NeedsDtError("an interval in seconds needs the control period dt", vpos,
                                "pass --robot NAME (its dt) or --dt SECONDS, or write the bound in steps")
            steps = v.seconds / self.dt
            if not math.isfinite(steps):  # before round(), which cannot take inf
                raise IntervalError(f"{v.seconds:g} s is not a finite number of steps at dt = {self.dt:g} s", vpos)
            if abs(steps - round(steps)) > STEP_TOL * max(1.0, abs(steps)):  # 8 digits: 6.99999, not 7
                raise IntervalError(f"{v.seconds:g} s is {steps:.8g} steps at dt = {fmt_dt(self.dt)} s, not a whole "
                                    "number", vpos, f"use a multiple of {fmt_dt(self.dt)} s")
            n = round(steps)
        elif isinstance(v, Num):
            if v.value != math.floor(v.value):
                raise IntervalError(f"interval bound {v.value:g} is not a whole number of steps", vpos,
                                    "plain numbers are steps; add a unit for seconds, e.g. 2.5s")
            n = int(v.value)
        else:
            raise TypeMismatchError(f"an interval bound must be a constant number of steps or a duration, got "
                                    f"{V.describe(v)}", vpos)
        if n < 0:
            raise IntervalError(f"interval bound {n} is negative", vpos, "intervals count forward from now")
        if n > MAX_BOUND:
            shown = f"{n:,}" if n < 10**15 else f"{n:.3g}"  # 1,000,000,001 is not shown as the limit itself
            raise IntervalError(f"interval bound {shown} steps exceeds the limit of {MAX_BOUND:,} steps", vpos)
        return n

    def compare(self, meta: Any, ch: list[Any]) -> Formula:
        pos = mpos(meta)
        op = str(ch[1])
        lhs = V.need_scalar(ch[0], pos, f"left of '{op}'")
        rhs = V.need_scalar(ch[2], pos, f"right of '{op}'")
        mu = V.binop("-", lhs, rhs, pos) if op in (">=", ">") else V.binop("-", rhs, lhs, pos)
        # A comparison of constants stays a predicate: its robustness is the difference (1 > 2 is
        # -1, as rtamt and the standard semantics have it), not the +-1e6 of 'true' / 'false'.
        return Predicate(mu, lhs, op, rhs, pos=pos)

    def in_region(self, meta: Any, ch: list[Any], negated: bool = False) -> Formula:
        pos = mpos(meta)
        x, reg = ch[0], ch[-1]
        if not isinstance(reg, (Box, Ball)):
            raise TypeMismatchError(f"'in' needs a region on its right, got {V.describe(reg)}",
                                    getattr(reg, "pos", pos) or pos, "define one with region NAME = box(...)")
        e = V.need_number(x, pos, "left of 'in'")
        if max(e.shape, 1) != reg.dim:
            label = repr(reg.name) if reg.name else f"inline {reg.kind}"
            raise V.ShapeError(f"{V.describe(e)} tested against the {reg.dim}-dimensional region {label}", pos)
        return InRegion(e, reg, negated, pos=pos)

    def not_in_region(self, meta: Any, ch: list[Any]) -> Formula:
        return self.in_region(meta, ch, negated=True)
