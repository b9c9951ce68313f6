"""The expression rules of the spec builder: numbers, durations, names, calls, vectors, operators.

:class:`TermRules` is a mixin of :class:`stlctl.spec.builder.Builder`; each method turns one Lark
rule's children into an AST node (constants folded by :mod:`stlctl.spec.values`). Numbers are
checked where they enter: a literal that overflows a float (``1e400``) or a name that reads as a
non-finite number (``nan``, ``inf``) is refused with its position, so no inf or NaN reaches the
robustness, the CBF rows or the JSON output.
"""

from __future__ import annotations

import math
from typing import Any

from lark import Token, Transformer_NonRecursive, v_args

from stlctl.spec import values as V
from stlctl.spec.ast import BoolConst, Expr, Num, Pos, Signal
from stlctl.spec.errors import SpecError, TypeMismatchError, UnknownNameError

COMPONENTS = {"x": 0, "y": 1, "z": 2}


class OpenSignals(dict):
    """Declared signal dimensions (``load_spec(text, signals={"p": 2})`` without a robot) beside
    which any other free name is still a scalar signal, as with no declaration at all."""

NON_FINITE_NAMES = ("nan", "inf", "infinity")


def tpos(tok: Token) -> Pos:
    """The position of a token."""
    return Pos(tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def mpos(meta: Any) -> Pos:
    """The position of a rule (its Lark meta); ``Pos()`` when it has none."""
    if getattr(meta, "empty", True):
        return Pos()
    return Pos(meta.line, meta.column, meta.end_line, meta.end_column)


def finite_literal(tok: Token, pos: Pos) -> float:
    """The float value of a NUMBER token; refuses literals beyond the float range (``1e400``)."""
    value = float(tok)
    if not math.isfinite(value):
        raise SpecError(f"the number {tok} is too large (beyond the range of a 64-bit float)", pos,
                        "numbers must be finite; the largest is about 1.8e308")
    return value


@v_args(meta=True)
class TermRules(Transformer_NonRecursive):
    """Lark callbacks for expressions; the builder subclasses it and provides env, signals, out.

    Non-recursive (Lark's ``Transformer_NonRecursive``), so deeply nested text cannot exhaust
    Python's stack while it is built; the nesting limit is checked on the result.
    """

    env: dict[str, tuple[str, Any, Pos]]
    defined_at: dict[str, Pos]
    signals: dict[str, int] | None
    signal_origin: str
    out: Any
    angles: list[Pos]

    def binop(self, meta: Any, ch: list[Any]) -> Expr:
        op = "^" if str(ch[1]) == "**" else str(ch[1])
        return V.binop(op, ch[0], ch[2], mpos(meta))

    def neg(self, meta: Any, ch: list[Any]) -> Any:
        return V.neg(ch[0], mpos(meta))

    def component(self, meta: Any, ch: list[Any]) -> Expr:
        tok = ch[1]
        if str(tok) not in COMPONENTS:
            raise V.ShapeError(f"unknown component .{tok}", tpos(tok), "use .x .y .z, or [i] for any index")
        return V.component(ch[0], COMPONENTS[str(tok)], mpos(meta), f".{tok}")

    def index(self, meta: Any, ch: list[Any]) -> Expr:
        pos = mpos(meta)
        i = ch[2]
        if not isinstance(i, Num) or i.value != int(i.value):
            raise TypeMismatchError("an index must be a constant whole number", getattr(i, "pos", pos) or pos)
        return V.component(ch[0], int(i.value), pos, f"[{int(i.value)}]")

    def number(self, meta: Any, ch: list[Any]) -> Num:
        pos = tpos(ch[0])
        return Num(finite_literal(ch[0], pos), pos=pos)

    def quantity(self, meta: Any, ch: list[Any]) -> Any:
        unit, pos = str(ch[1]), mpos(meta)
        value = finite_literal(ch[0], pos)
        if unit in ("deg", "rad"):
            self.angles.append(pos)
            return Num(math.radians(value) if unit == "deg" else value, pos=pos)
        return V.Quantity(value / 1000.0 if unit == "ms" else value, pos)

    def true(self, meta: Any, ch: list[Any]) -> BoolConst:
        return BoolConst(True, pos=mpos(meta))

    def false(self, meta: Any, ch: list[Any]) -> BoolConst:
        return BoolConst(False, pos=mpos(meta))

    def vector(self, meta: Any, ch: list[Any]) -> Expr:
        items = [c for c in ch if not isinstance(c, Token)]
        return V.vector(items, mpos(meta))

    def call(self, meta: Any, ch: list[Any]) -> Any:
        fn, args = ch[0], [c for c in ch[1:] if not isinstance(c, Token)]
        if str(fn) not in V.FUNCTIONS:
            raise UnknownNameError(f"unknown function {str(fn)!r}", tpos(fn),
                                   f"functions: {', '.join(V.FUNCTIONS)}")
        return V.call(str(fn), args, mpos(meta))

    def name(self, meta: Any, ch: list[Any]) -> Any:
        tok = ch[0]
        name, pos = str(tok), tpos(tok)
        if name in self.env:
            return self.env[name][1]
        if self.signals is not None and name in self.signals:
            return Signal(name, self.signals[name], pos=pos)
        later = self.defined_at.get(name)
        if later is not None:
            inside = (later.line, later.col) < (pos.line, pos.col)
            where = "inside its own definition" if inside else "before its definition"
            raise UnknownNameError(f"{name!r} is used {where} (line {later.line})", pos,
                                   "a name can be used only after its definition: statements are read in order")
        if name.lower() in NON_FINITE_NAMES:
            raise SpecError(f"{name!r} is not a value a spec may use: every number must be finite", pos,
                            "write a finite bound, or leave the comparison out")
        if self.signals is None or isinstance(self.signals, OpenSignals):
            self.out.free_signals.add(name)
            return Signal(name, 1, pos=pos)
        known = sorted(set(self.signals) | set(self.env))
        hint = suggest(name, known, self.signals, self.signal_origin)
        if name.lower() in ("true", "false"):
            hint = f"keywords are lower case: write {name.lower()!r}; " + hint
        if name.lower() == "pi":  # no built-in constants: say how to get one
            hint = "stlctl has no built-in pi: write 'const pi = 3.141592653589793', or angles in deg (180deg); " + hint
        raise UnknownNameError(f"unknown name {name!r}", pos, hint)


def suggest(name: str, known: list[str], signals: dict[str, int], origin: str = "the robot's signals") -> str:
    """``did you mean 'p'? the robot's signals: p (2), v``."""
    import difflib

    close = difflib.get_close_matches(name, known, n=1)
    sigs = ", ".join(f"{s} ({d})" if d > 1 else s for s, d in signals.items())
    return (f"did you mean {close[0]!r}? " if close else "") + f"{origin}: {sigs or 'none'}"
