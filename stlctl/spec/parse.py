"""Parse ``.stl`` text into a typed, position-carrying AST.

The Lark grammar (``grammar.lark``) gives a parse tree; :class:`_Builder`, a Lark Transformer,
turns it bottom-up into :mod:`stlctl.spec.ast` nodes while resolving names, checking shapes and
converting durations to steps. Statements are transformed in order, so a name is visible from
the statement after its definition on. ``let`` bindings are substituted where they are used.
"""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources
from typing import Any

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from stlctl.spec import values as V
from stlctl.spec.ast import (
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
    Signal,
    Until,
    make_and,
    make_or,
)
from stlctl.spec.errors import (
    IntervalError,
    RedefinitionError,
    Source,
    SpecError,
    SpecSyntaxError,
    TypeMismatchError,
    UnitError,
    UnknownNameError,
)

COMPONENTS = {"x": 0, "y": 1, "z": 2}
STEP_TOL = 1e-6  # relative tolerance when turning seconds into whole steps

TOKEN_NAMES = {
    "RBRACK": "']'", "LBRACK": "'['", "RPAR": "')'", "LPAR": "'('", "COMMA": "','", "COLON": "':'",
    "NAME": "a name", "NUMBER": "a number", "UNIT": "a unit (s, ms, deg)", "CMP": "a comparison (>= > <= <)",
    "_AND": "'and'", "_OR": "'or'", "IMPLIES": "'->'", "NOT": "'not'", "IN": "'in'", "UNTIL": "'U'",
    "EVENTUALLY": "'F'", "ALWAYS": "'G'", "ADDOP": "'+' or '-'", "MULOP": "'*' or '/'", "POW": "'^'",
    "EQUAL": "'='", "MINUS": "'-'", "PLUS": "'+'", "DOT": "'.'", "TRUE": "'true'", "FALSE": "'false'",
    "CONST": "'const'", "REGION": "'region'", "LET": "'let'", "TASK": "'task'", "SAFETY": "'safety'",
    "$END": "the end of the file",
}


@lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = resources.files("stlctl.spec").joinpath("grammar.lark").read_text()
    return Lark(grammar, parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=False)


def fmt_dt(dt: float) -> str:
    """``0.1666..`` -> ``1/6``; plain decimals otherwise."""
    from fractions import Fraction

    f = Fraction(dt).limit_denominator(1000)
    if f.denominator > 1 and abs(float(f) - dt) < 1e-9 and float(f) != round(dt, 6):
        return f"{f.numerator}/{f.denominator}"
    return f"{dt:g}"


def _tpos(tok: Token) -> Pos:
    return Pos(tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def _mpos(meta: Any) -> Pos:
    if getattr(meta, "empty", True):
        return Pos()
    return Pos(meta.line, meta.column, meta.end_line, meta.end_column)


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
class _Builder(Transformer):
    def __init__(self, signals: dict[str, int] | None, dt: float | None) -> None:
        super().__init__(visit_tokens=False)
        self.signals, self.dt = signals, dt
        self.env: dict[str, tuple[str, Any, Pos]] = {}
        self.out = ParsedSpec()

    # ------------------------------------------------------------ statements
    def _define(self, tok: Token, kind: str, value: Any) -> None:
        name, pos = str(tok), _tpos(tok)
        if name in self.env:
            first = self.env[name][2]
            raise RedefinitionError(f"{name!r} is already defined (line {first.line})", pos,
                                    "each const, region and let name can be defined once")
        if self.signals is not None and name in self.signals:
            raise RedefinitionError(f"{name!r} is a signal of the robot and cannot be redefined", pos)
        if name in V.FUNCTIONS or name in ("task", "safety"):
            raise RedefinitionError(f"{name!r} is a reserved word", pos)
        self.env[name] = (kind, value, pos)

    def const_def(self, meta: Any, ch: list[Any]) -> None:
        name, value = ch
        if isinstance(value, Expr) and not V.is_const(value):
            raise TypeMismatchError(f"const {name} needs a constant value", _mpos(meta),
                                    "use 'let' to name an expression of signals")
        if not isinstance(value, (Expr, V.Quantity)):
            raise TypeMismatchError(f"const {name} must be a number, a vector or a duration, got "
                                    f"{V.describe(value)}", _mpos(meta),
                                    "use 'region' for boxes and balls, 'let' for formulas")
        self._define(name, "const", value)
        self.out.consts[str(name)] = value

    def region_def(self, meta: Any, ch: list[Any]) -> None:
        name, value = ch
        if not isinstance(value, (Box, Ball)):
            raise TypeMismatchError(f"region {name} must be box(lo, hi) or ball(centre, radius), got "
                                    f"{V.describe(value)}", _mpos(meta))
        value = type(value)(str(name), *[getattr(value, f) for f in
                                         (("lo", "hi") if isinstance(value, Box) else ("center", "radius"))])
        self._define(name, "region", value)
        self.out.regions[str(name)] = value

    def let_def(self, meta: Any, ch: list[Any]) -> None:
        self._define(ch[0], "let", ch[1])

    def task_def(self, meta: Any, ch: list[Any]) -> None:
        self.out.task, self.out.task_pos = self._top("task", ch[0], _mpos(meta), self.out.task)

    def safety_def(self, meta: Any, ch: list[Any]) -> None:
        self.out.safety, self.out.safety_pos = self._top("safety", ch[0], _mpos(meta), self.out.safety)

    def _top(self, what: str, value: Any, pos: Pos, old: Formula | None) -> tuple[Formula, Pos]:
        if old is not None:
            raise RedefinitionError(f"{what} is defined twice", pos, f"combine both parts with 'and' in one {what}")
        return self._formula(value, pos, what), pos

    def start(self, meta: Any, ch: list[Any]) -> ParsedSpec:
        return self.out

    # ------------------------------------------------------------ formulas
    def _formula(self, v: Any, pos: Pos, what: str) -> Formula:
        if isinstance(v, Formula):
            return v
        raise TypeMismatchError(f"{what} needs a formula, got {V.describe(v)}", getattr(v, "pos", pos) or pos,
                                "compare it with something, e.g. x >= 0, or test a region, e.g. p in goal")

    def implies(self, meta: Any, ch: list[Any]) -> Formula:
        pos = _mpos(meta)
        return Implies(self._formula(ch[0], pos, "'->'"), self._formula(ch[2], pos, "'->'"), pos=pos)

    def disj(self, meta: Any, ch: list[Any]) -> Formula:
        pos = _mpos(meta)
        return make_or([self._formula(c, pos, "'or'") for c in ch], pos=pos)

    def conj(self, meta: Any, ch: list[Any]) -> Formula:
        pos = _mpos(meta)
        return make_and([self._formula(c, pos, "'and'") for c in ch], pos=pos)

    def negation(self, meta: Any, ch: list[Any]) -> Formula:
        pos = _mpos(meta)
        f = self._formula(ch[1], pos, "'not'")
        if isinstance(f, BoolConst):
            return BoolConst(not f.value, pos=pos)
        return f.child if isinstance(f, Not) else Not(f, pos=pos)

    def eventually(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[1], _mpos(meta)
        return Eventually(a, b, self._formula(ch[2], pos, f"'{ch[0]}'"), pos=pos)

    def always(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[1], _mpos(meta)
        return Always(a, b, self._formula(ch[2], pos, f"'{ch[0]}'"), pos=pos)

    def until(self, meta: Any, ch: list[Any]) -> Formula:
        (a, b), pos = ch[2], _mpos(meta)
        return Until(a, b, self._formula(ch[0], pos, "'U'"), self._formula(ch[3], pos, "'U'"), pos=pos)

    def interval(self, meta: Any, ch: list[Any]) -> tuple[int, int]:
        pos = _mpos(meta)
        lo, hi = self._steps(ch[1], pos), self._steps(ch[3], pos)
        if lo > hi:
            raise IntervalError(f"the interval [{lo}, {hi}] (steps) is empty: its lower bound exceeds the upper",
                                pos, "write [a, b] with a <= b")
        return lo, hi

    def _steps(self, v: Any, pos: Pos) -> int:
        vpos = getattr(v, "pos", pos) or pos
        if isinstance(v, V.Quantity):
            if self.dt is None:
                raise UnitError("an interval in seconds needs the control period dt", vpos,
                                "pass --robot NAME (its dt) or --dt SECONDS, or write the bound in steps")
            steps = v.seconds / self.dt
            if abs(steps - round(steps)) > STEP_TOL * max(1.0, abs(steps)):
                raise IntervalError(f"{v.seconds:g} s is {steps:.4g} steps at dt = {fmt_dt(self.dt)} s, not a whole "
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
        return n

    def compare(self, meta: Any, ch: list[Any]) -> Formula:
        pos = _mpos(meta)
        op = str(ch[1])
        lhs = V.need_scalar(ch[0], pos, f"left of '{op}'")
        rhs = V.need_scalar(ch[2], pos, f"right of '{op}'")
        mu = V.binop("-", lhs, rhs, pos) if op in (">=", ">") else V.binop("-", rhs, lhs, pos)
        if isinstance(mu, Num):
            return BoolConst(mu.value > 0 or (mu.value == 0 and op in (">=", "<=")), pos=pos)
        return Predicate(mu, lhs, op, rhs, pos=pos)

    def in_region(self, meta: Any, ch: list[Any], negated: bool = False) -> Formula:
        pos = _mpos(meta)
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

    # ------------------------------------------------------------ expressions
    def binop(self, meta: Any, ch: list[Any]) -> Expr:
        op = "^" if str(ch[1]) == "**" else str(ch[1])
        return V.binop(op, ch[0], ch[2], _mpos(meta))

    def neg(self, meta: Any, ch: list[Any]) -> Any:
        return V.neg(ch[0], _mpos(meta))

    def component(self, meta: Any, ch: list[Any]) -> Expr:
        tok = ch[1]
        if str(tok) not in COMPONENTS:
            raise V.ShapeError(f"unknown component .{tok}", _tpos(tok), "use .x .y .z, or [i] for any index")
        return V.component(ch[0], COMPONENTS[str(tok)], _mpos(meta), f".{tok}")

    def index(self, meta: Any, ch: list[Any]) -> Expr:
        pos = _mpos(meta)
        i = ch[2]
        if not isinstance(i, Num) or i.value != int(i.value):
            raise TypeMismatchError("an index must be a constant whole number", getattr(i, "pos", pos) or pos)
        return V.component(ch[0], int(i.value), pos, f"[{int(i.value)}]")

    def number(self, meta: Any, ch: list[Any]) -> Num:
        return Num(float(ch[0]), pos=_tpos(ch[0]))

    def quantity(self, meta: Any, ch: list[Any]) -> Any:
        value, unit, pos = float(ch[0]), str(ch[1]), _mpos(meta)
        if unit == "deg":
            return Num(math.radians(value), pos=pos)
        if unit == "rad":
            return Num(value, pos=pos)
        return V.Quantity(value / 1000.0 if unit == "ms" else value, pos)

    def true(self, meta: Any, ch: list[Any]) -> BoolConst:
        return BoolConst(True, pos=_mpos(meta))

    def false(self, meta: Any, ch: list[Any]) -> BoolConst:
        return BoolConst(False, pos=_mpos(meta))

    def vector(self, meta: Any, ch: list[Any]) -> Expr:
        items = [c for c in ch if not isinstance(c, Token)]
        return V.vector(items, _mpos(meta))

    def call(self, meta: Any, ch: list[Any]) -> Any:
        fn, args = ch[0], [c for c in ch[1:] if not isinstance(c, Token)]
        if str(fn) not in V.FUNCTIONS:
            raise UnknownNameError(f"unknown function {str(fn)!r}", _tpos(fn),
                                   f"functions: {', '.join(V.FUNCTIONS)}")
        return V.call(str(fn), args, _mpos(meta))

    def name(self, meta: Any, ch: list[Any]) -> Any:
        tok = ch[0]
        name, pos = str(tok), _tpos(tok)
        if name in self.env:
            return self.env[name][1]
        if self.signals is None:
            self.out.free_signals.add(name)
            return Signal(name, 1, pos=pos)
        if name in self.signals:
            return Signal(name, self.signals[name], pos=pos)
        known = sorted(set(self.signals) | set(self.env))
        raise UnknownNameError(f"unknown name {name!r}", pos, _suggest(name, known, self.signals))


def _suggest(name: str, known: list[str], signals: dict[str, int]) -> str:
    import difflib

    close = difflib.get_close_matches(name, known, n=1)
    sigs = ", ".join(f"{s} ({d})" if d > 1 else s for s, d in signals.items())
    return (f"did you mean {close[0]!r}? " if close else "") + f"the robot's signals: {sigs}"


def parse_text(text: str, name: str = "<spec>", signals: dict[str, int] | None = None,
               dt: float | None = None) -> ParsedSpec:
    """Parse spec text. ``signals`` maps signal names to dimensions (None: any free name is a scalar)."""
    source = Source(text, name)
    try:
        tree = _lark().parse(text)
        return _Builder(signals, dt).transform(tree)
    except VisitError as exc:
        if isinstance(exc.orig_exc, SpecError):
            raise exc.orig_exc.with_source(source) from None
        raise
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text).with_source(source) from None


def _end_pos(text: str) -> Pos:
    lines = text.rstrip().splitlines() or [""]
    n = len(lines)
    return Pos(n, len(lines[-1]) + 1, n, len(lines[-1]) + 2)


def _syntax_error(exc: UnexpectedInput, text: str) -> SpecError:
    if isinstance(exc, UnexpectedCharacters):
        pos = Pos(exc.line, exc.column, exc.line, exc.column + 1)
        return SpecSyntaxError(f"unexpected character {exc.char!r}", pos, "check for a typo or a missing operator")
    if isinstance(exc, UnexpectedEOF):
        return SpecSyntaxError("the file ends in the middle of a statement", _end_pos(text))
    assert isinstance(exc, UnexpectedToken)
    tok = exc.token
    expected = sorted(exc.expected)
    shown = [TOKEN_NAMES.get(t, t.lower()) for t in expected if not t.startswith("__")]
    hint = "expected " + ", ".join(dict.fromkeys(shown)) if shown else ""
    if tok.type == "$END":
        return SpecSyntaxError("the file ends in the middle of a statement", _end_pos(text), hint)
    prev = _previous_token(exc)
    if "LBRACK" in expected and prev is not None and prev.type in ("EVENTUALLY", "ALWAYS", "UNTIL"):
        return SpecSyntaxError(f"'{prev}' needs a time interval", _tpos(prev),
                               f"write {prev}[a, b] with bounds in steps or seconds, e.g. {prev}[0, 2.5s]")
    pos = _tpos(tok)
    if pos.end_col <= pos.col:
        pos = Pos(pos.line, pos.col, pos.line, pos.col + max(1, len(str(tok))))
    if tok.type == "EQUAL" and "CMP" in expected:
        return SpecSyntaxError("'=' is not a comparison", pos, "use >=, <=, > or <")
    return SpecSyntaxError(f"unexpected {str(tok)!r}", pos, hint)


def _previous_token(exc: UnexpectedToken) -> Token | None:
    hist = getattr(exc, "token_history", None)
    if hist:
        return hist[-1]
    return None
