"""Print formulas and expressions back as stlctl source text (re-parseable), and as trees.

Intervals are printed in steps, constants folded, regions by name; parentheses only where the
grammar's precedence needs them.
"""

from __future__ import annotations

from stlctl.spec.ast import (
    Always,
    And,
    BinOp,
    BoolConst,
    Call,
    Eventually,
    Expr,
    Formula,
    Implies,
    Index,
    InRegion,
    Neg,
    Not,
    Num,
    Or,
    Predicate,
    Signal,
    Until,
    Vec,
    VecConst,
    horizon,
)

# Binding strength, loosest first (matches grammar.lark).
_F_PREC = {Implies: 1, Or: 2, And: 3, Until: 4, Not: 5, Eventually: 5, Always: 5}
_E_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 4}
_ATOM = 9


def num(v: float) -> str:
    """Shortest text that reads back as the same float."""
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def expr_text(e: Expr) -> str:
    return _expr(e)[0]


def _expr(e: Expr) -> tuple[str, int]:
    if isinstance(e, Num):
        return (num(e.value), _ATOM) if e.value >= 0 else (num(e.value), 3)
    if isinstance(e, VecConst):
        return "[" + ", ".join(num(v) for v in e.values) + "]", _ATOM
    if isinstance(e, Signal):
        return e.name, _ATOM
    if isinstance(e, Vec):
        return "[" + ", ".join(expr_text(x) for x in e.items) + "]", _ATOM
    if isinstance(e, Index):
        inner, p = _expr(e.expr)
        inner = inner if p >= _ATOM else f"({inner})"
        return inner + ("." + "xyz"[e.index] if e.index < 3 else f"[{e.index}]"), _ATOM
    if isinstance(e, Neg):
        inner, p = _expr(e.expr)
        return "-" + (inner if p >= 3 else f"({inner})"), 3
    if isinstance(e, Call):
        return f"{e.fn}(" + ", ".join(expr_text(a) for a in e.args) + ")", _ATOM
    if isinstance(e, BinOp):
        prec = _E_PREC[e.op]
        lt, lp = _expr(e.lhs)
        rt, rp = _expr(e.rhs)
        if e.op == "^":  # right-associative
            lt = lt if lp > prec else f"({lt})"
            rt = rt if rp >= 3 else f"({rt})"
        else:
            lt = lt if lp >= prec else f"({lt})"
            rt = rt if rp > prec else f"({rt})"
        return f"{lt} {e.op} {rt}" if e.op != "^" else f"{lt}^{rt}", prec
    raise TypeError(f"not an expression: {e!r}")


def formula_text(f: Formula) -> str:
    return _formula(f)[0]


def _wrap(f: Formula, min_prec: int) -> str:
    text, p = _formula(f)
    return text if p >= min_prec else f"({text})"


def _formula(f: Formula) -> tuple[str, int]:
    if isinstance(f, BoolConst):
        return ("true" if f.value else "false"), _ATOM
    if isinstance(f, Predicate):
        return f"{expr_text(f.lhs)} {f.op} {expr_text(f.rhs)}", 6
    if isinstance(f, InRegion):
        return f"{_expr_atomish(f.expr)} {'not in' if f.negated else 'in'} {region_text(f.region)}", 6
    if isinstance(f, Not):
        return "not " + _wrap(f.child, 5), 5
    if isinstance(f, (Eventually, Always)):
        op = "F" if isinstance(f, Eventually) else "G"
        return f"{op}[{f.a}, {f.b}] " + _wrap(f.child, 6), 5
    if isinstance(f, Until):
        return f"{_wrap(f.lhs, 5)} U[{f.a}, {f.b}] {_wrap(f.rhs, 5)}", 4
    if isinstance(f, And):
        return " and ".join(_wrap(c, 4) for c in f.children), 3
    if isinstance(f, Or):
        return " or ".join(_wrap(c, 3) for c in f.children), 2
    if isinstance(f, Implies):
        return f"{_wrap(f.lhs, 2)} -> {_wrap(f.rhs, 1)}", 1
    raise TypeError(f"not a formula: {f!r}")


def _expr_atomish(e: Expr) -> str:
    return expr_text(e)


def region_text(r: object) -> str:
    if getattr(r, "name", ""):
        return r.name  # type: ignore[attr-defined]
    if r.kind == "box":  # type: ignore[attr-defined]
        return f"box([{', '.join(map(num, r.lo))}], [{', '.join(map(num, r.hi))}])"  # type: ignore[attr-defined]
    return f"ball([{', '.join(map(num, r.center))}], {num(r.radius)})"  # type: ignore[attr-defined]


def spec_source(task: Formula | None, safety: Formula | None, regions: dict) -> str:
    """A complete, re-parseable ``.stl`` text (regions, then task and safety)."""
    lines = [f"region {name} = {region_text(type(r)('', *_region_args(r)))}" for name, r in regions.items()
             if r.name]  # unnamed (inline) regions print where they are used
    if task is not None:
        lines.append(f"task = {formula_text(task)}")
    if safety is not None:
        lines.append(f"safety = {formula_text(safety)}")
    return "\n".join(lines) + "\n"


def _region_args(r: object) -> tuple:
    return (r.lo, r.hi) if r.kind == "box" else (r.center, r.radius)  # type: ignore[attr-defined]


def tree_lines(f: Formula, dt: float | None = None) -> list[tuple[int, str]]:
    """``(depth, label)`` rows of the formula tree, with each node's horizon."""
    rows: list[tuple[int, str]] = []

    def label(n: Formula) -> str:
        h = horizon(n)
        hs = f"  [hrz {h}" + (f" = {h * dt:.4g} s]" if dt else "]") if h else ""
        if isinstance(n, And):
            return "and" + hs
        if isinstance(n, Or):
            return "or" + hs
        if isinstance(n, Implies):
            return "->" + hs
        if isinstance(n, Not):
            return "not" + hs
        if isinstance(n, (Eventually, Always, Until)):
            op = "F" if isinstance(n, Eventually) else ("G" if isinstance(n, Always) else "U")
            secs = f" ({n.a * dt:.4g}s..{n.b * dt:.4g}s)" if dt else ""
            return f"{op}[{n.a}, {n.b}]{secs}" + hs
        return formula_text(n)

    def walk(n: Formula, depth: int) -> None:
        rows.append((depth, label(n)))
        kids: tuple[Formula, ...] = ()
        if isinstance(n, (And, Or)):
            kids = n.children
        elif isinstance(n, (Not, Eventually, Always)):
            kids = (n.child,)
        elif isinstance(n, (Implies, Until)):
            kids = (n.lhs, n.rhs)
        for k in kids:
            walk(k, depth + 1)

    walk(f, 0)
    return rows
