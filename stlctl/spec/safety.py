"""Safety conjuncts as control barrier functions.

The safety filter needs every conjunct of ``safety`` in the form ``G[a,b] (b(s) >= 0)`` with
``b`` a polynomial of degree <= 2 in the signal components ``s``::

    b(s) = s^T Q s + q^T s + c

and it needs to know which kind it is, because that decides how the QP treats it:

* ``affine``            (Q = 0): an exact linear constraint;
* ``concave quadratic`` (Q <= 0): ``{b >= 0}`` is convex; kept quadratic;
* ``convex quadratic``  (Q >= 0): e.g. staying out of a ball; linearised (a convex function lies
  above its tangent, so the linearised constraint is a sound inner approximation).

Anything else (indefinite quadratics, ``abs``/``min``/``sqrt``, disjunctions, nested temporal
operators) is rejected with a :class:`SafetyClassError` that says why. ``norm(E) >= r`` with
affine ``E`` and constant ``r >= 0`` is squared into ``||E||^2 - r^2 >= 0``; ``p in box`` gives one
affine barrier per face; ``not`` of a predicate is the predicate flipped (``not (x >= 1)`` is ``x < 1``),
and ``abs(E) <= c`` two rows ``E <= c``, ``-E <= c``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from stlctl.spec.ast import (
    Always,
    And,
    Ball,
    BinOp,
    Box,
    Call,
    Expr,
    Formula,
    Index,
    InRegion,
    Neg,
    Num,
    Predicate,
    Signal,
    Vec,
    VecConst,
    conjuncts,
)
from stlctl.spec.errors import SafetyClassError
from stlctl.spec.values import safety_atoms

if TYPE_CHECKING:
    import torch

Var = tuple[str, int]  # (signal name, component)
EIG_TOL = 1e-12


class NotQuadratic(Exception):
    """The expression is not a polynomial of degree <= 2 in the signals."""


@dataclass(frozen=True)
class Poly:
    """``c + sum lin[v] v + sum quad[(v, w)] v w`` (keys of ``quad`` are sorted pairs)."""

    c: float = 0.0
    lin: tuple[tuple[Var, float], ...] = ()
    quad: tuple[tuple[tuple[Var, Var], float], ...] = ()

    @property
    def degree(self) -> int:
        return 2 if self.quad else (1 if self.lin else 0)

    def __add__(self, o: Poly) -> Poly:
        return _poly(self.c + o.c, _merge(self.lin, o.lin), _merge(self.quad, o.quad))

    def scale(self, k: float) -> Poly:
        return _poly(self.c * k, tuple((v, a * k) for v, a in self.lin), tuple((v, a * k) for v, a in self.quad))

    def __mul__(self, o: Poly) -> Poly:
        if self.degree + o.degree > 2:
            raise NotQuadratic("a product of degree higher than 2")
        # (c1 + L1 + Q1)(c2 + L2 + Q2) = c2(c1 + L1 + Q1) + c1(c2 + L2 + Q2) - c1 c2 + L1 L2
        out = self.scale(o.c) + o.scale(self.c) + Poly(-self.c * o.c)
        quad: dict = {}
        for v, a in self.lin:
            for w, b in o.lin:
                key = (v, w) if v <= w else (w, v)
                quad[key] = quad.get(key, 0.0) + a * b
        return out + _poly(0.0, (), tuple(quad.items()))


def _merge(a: tuple, b: tuple) -> tuple:
    d: dict = dict(a)
    for k, v in b:
        d[k] = d.get(k, 0.0) + v
    return tuple((k, v) for k, v in d.items() if v != 0.0)


def _poly(c: float, lin: tuple, quad: tuple) -> Poly:
    return Poly(float(c), tuple((k, v) for k, v in lin if v != 0.0), tuple((k, v) for k, v in quad if v != 0.0))


def to_polys(e: Expr) -> list[Poly]:
    """An expression as one polynomial per component (a scalar gives a list of one)."""
    if isinstance(e, Num):
        return [Poly(e.value)]
    if isinstance(e, VecConst):
        return [Poly(v) for v in e.values]
    if isinstance(e, Signal):
        return [Poly(0.0, (((e.name, i), 1.0),)) for i in range(e.dim)]
    if isinstance(e, Vec):
        return [p for item in e.items for p in to_polys(item)]
    if isinstance(e, Index):
        return [to_polys(e.expr)[e.index]]
    if isinstance(e, Neg):
        return [p.scale(-1.0) for p in to_polys(e.expr)]
    if isinstance(e, BinOp):
        if (e.op == "^" and isinstance(e.lhs, Call) and e.lhs.fn == "norm" and isinstance(e.rhs, Num)
                and e.rhs.value == 2.0):
            return [_sum_squares(to_polys(e.lhs.args[0]))]
        a, b = to_polys(e.lhs), to_polys(e.rhs)
        if e.op in "+-":
            sign = 1.0 if e.op == "+" else -1.0
            return [x + y.scale(sign) for x, y in zip(a, b, strict=True)]
        if e.op == "*":
            if len(a) == 1:
                return [a[0] * y for y in b]
            return [x * b[0] for x in a]
        if e.op == "/":
            if b[0].degree:
                raise NotQuadratic("division by a signal")
            if b[0].c == 0:  # `p.x / (p.y - p.y)`: the parser folds only constants
                raise NotQuadratic("division by an expression that is 0 for every signal")
            return [x.scale(1.0 / b[0].c) for x in a]
        if e.op == "^":
            k = b[0].c
            if k not in (0.0, 1.0, 2.0):
                raise NotQuadratic(f"a power {k:g} (only ^0, ^1, ^2 keep it quadratic)")
            return [Poly(1.0)] if k == 0 else ([a[0]] if k == 1 else [a[0] * a[0]])
    if isinstance(e, Call):
        if e.fn == "dot":
            return [_dot(to_polys(e.args[0]), to_polys(e.args[1]))]
        if e.fn == "norm":
            raise NotQuadratic("norm() other than 'norm(E) >= r' or 'norm(E) <= r' with a constant r")
        raise NotQuadratic(f"{e.fn}() is not polynomial")
    raise NotQuadratic(f"unsupported expression {type(e).__name__}")


def _dot(a: list[Poly], b: list[Poly]) -> Poly:
    out = Poly()
    for x, y in zip(a, b, strict=True):
        out = out + x * y
    return out


def _sum_squares(ps: list[Poly]) -> Poly:
    for p in ps:
        if p.degree > 1:
            raise NotQuadratic("norm() of a non-affine expression")
    return _dot(ps, ps)


@dataclass(frozen=True)
class Barrier:
    """One CBF row: ``b(s) = s^T Q s + q^T s + c >= 0`` on steps ``[a, b]`` (see module docstring)."""

    conjunct: Formula
    a: int
    b: int
    kind: str
    variables: tuple[Var, ...]
    Q: np.ndarray
    q: np.ndarray
    c: float
    label: str = ""

    def value(self, signals: dict[str, torch.Tensor]) -> torch.Tensor:
        """``b`` on signals ``name -> (..., d)``; differentiable."""
        import torch  # here: parsing and checking a spec never needs torch (fast start)

        s = torch.stack([signals[n][..., i] for n, i in self.variables], dim=-1)
        Q = torch.as_tensor(self.Q, dtype=s.dtype, device=s.device)
        q = torch.as_tensor(self.q, dtype=s.dtype, device=s.device)
        return ((s @ Q) * s).sum(-1) + s @ q + self.c


def _barrier_from_poly(p: Poly, conj: Formula, a: int, b: int, label: str) -> Barrier:
    if p.degree == 0:
        raise SafetyClassError("this safety predicate does not depend on any signal", conj.pos)
    variables = sorted({v for v, _ in p.lin} | {v for pair, _ in p.quad for v in pair})
    idx = {v: i for i, v in enumerate(variables)}
    n = len(variables)
    Q, q = np.zeros((n, n)), np.zeros(n)
    for (v, w), coef in p.quad:
        i, j = idx[v], idx[w]
        if i == j:
            Q[i, i] += coef
        else:
            Q[i, j] += coef / 2
            Q[j, i] += coef / 2
    for v, coef in p.lin:
        q[idx[v]] += coef
    if not Q.any():
        kind = "affine"
    else:
        eig = np.linalg.eigvalsh(Q)
        scale = max(1.0, float(np.abs(eig).max()))
        if eig.max() <= EIG_TOL * scale:
            kind = "concave quadratic"
        elif eig.min() >= -EIG_TOL * scale:
            kind = "convex quadratic"
        else:
            raise SafetyClassError("an indefinite quadratic (neither concave nor convex in the signals)",
                                   conj.pos, "a safety filter needs affine, concave or convex quadratic barriers")
    return Barrier(conj, a, b, kind, tuple(variables), Q, q, p.c, label)


def _region_barriers(pred: InRegion, conj: Formula, a: int, b: int, label: str) -> list[Barrier]:
    ps = to_polys(pred.expr)
    reg = pred.region
    if isinstance(reg, Box):
        if pred.negated:
            raise SafetyClassError(f"'not in' a box ({reg.name or 'inline'}) is a disjunction, not one barrier",
                                   pred.pos, "describe the obstacle with a ball, or split it into several "
                                   "affine constraints you can write as a conjunction")
        rows = []
        for i, (lo, hi) in enumerate(zip(reg.lo, reg.hi, strict=True)):
            rows.append(_barrier_from_poly(ps[i] + Poly(-lo), conj, a, b, f"{label} [{i}] >= {lo:g}"))
            rows.append(_barrier_from_poly(ps[i].scale(-1.0) + Poly(hi), conj, a, b, f"{label} [{i}] <= {hi:g}"))
        return rows
    assert isinstance(reg, Ball)
    d = [p + Poly(-c) for p, c in zip(ps, reg.center, strict=True)]
    sq = _sum_squares(d) + Poly(-reg.radius ** 2)
    return [_barrier_from_poly(sq if pred.negated else sq.scale(-1.0), conj, a, b, label)]


def _norm_compare(pred: Predicate) -> Poly | None:
    """``norm(E) >= r`` / ``r <= norm(E)`` (and the ``<=`` forms) as ``+-(||E||^2 - r^2)``."""
    for side, other, ge in ((pred.lhs, pred.rhs, pred.op in (">=", ">")), (pred.rhs, pred.lhs, pred.op in ("<=", "<"))):
        if isinstance(side, Call) and side.fn == "norm" and isinstance(other, Num) and other.value >= 0:
            sq = _sum_squares(to_polys(side.args[0])) + Poly(-other.value ** 2)
            return sq if ge else sq.scale(-1.0)
    return None


def classify_safety(safety: Formula | None, pretty: callable | None = None) -> list[Barrier]:
    """Split ``safety`` into barriers, or raise :class:`SafetyClassError` naming the bad conjunct."""
    if safety is None:
        return []
    out: list[Barrier] = []
    for conj in conjuncts(safety):
        if _constant_holds(conj):  # `and 1 < 2` beside the G's, as `and true`
            continue
        if not isinstance(conj, Always):
            raise SafetyClassError("each safety conjunct must be G[a,b] (predicate)", conj.pos,
                                   "move reachability and timing goals into 'task'")
        for pred in _predicates(conj.child, conj):
            if _constant_holds(pred):
                continue  # holds for every signal: no barrier row (as 'and true')
            # each row is named by its own predicate: `G (a and b)` gives a row for a and one for b
            label = pretty(pred) if pretty else ""
            try:
                if isinstance(pred, InRegion):
                    out.extend(_region_barriers(pred, conj, conj.a, conj.b, label))
                    continue
                poly = _norm_compare(pred)
                if poly is None:
                    (poly,) = to_polys(pred.mu)
                if poly.degree > 2:
                    raise NotQuadratic("degree above 2")
                out.append(_barrier_from_poly(poly, conj, conj.a, conj.b, label))
            except NotQuadratic as exc:
                raise SafetyClassError(f"safety predicate is not affine or quadratic in the signals: {exc}",
                                       pred.pos, "the CBF filter needs b(s) = s'Qs + q's + c >= 0") from None
    return out


def _constant_holds(f: Formula) -> bool:
    """True for a comparison of constants that holds; one that fails is an error; False for the rest."""
    if not (isinstance(f, Predicate) and isinstance(f.mu, Num)):
        return False
    if f.mu.value > 0 or (f.mu.value == 0 and f.op in (">=", "<=")):
        return True
    raise SafetyClassError("this comparison of constants is false, so safety never holds", f.pos)


def _predicates(f: Formula, conj: Formula) -> Sequence[Predicate | InRegion]:
    if (atoms := safety_atoms(f)) is not None:  # an atom; `not` of one flipped; abs(E) <= c as two rows
        return atoms
    if isinstance(f, And):  # G (x and y) == G x and G y
        return [p for c in f.children for p in _predicates(c, conj)]
    found = {"Or": "'or'", "Not": "'not'", "Implies": "'->'", "Always": "a G inside the G", "Eventually": "F",
             "Until": "U", "BoolConst": f"'{str(getattr(f, 'value', '')).lower()}'"}.get(type(f).__name__, "")
    raise SafetyClassError(f"inside G[{conj.a},{conj.b}] a safety conjunct needs a predicate, found "  # type: ignore[attr-defined]
                           f"{found or type(f).__name__.lower()}", f.pos,
                           "write safety as G[a,b] (b(signals) >= 0) and ...; temporal or boolean structure "
                           "other than 'and' belongs in 'task'")
