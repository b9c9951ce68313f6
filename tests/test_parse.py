"""The .stl language: parsing, names, units, shapes, positions, pretty printing."""

from __future__ import annotations

import math

import pytest

from stlctl.spec import parse_spec
from stlctl.spec.ast import (
    Always,
    And,
    Ball,
    Box,
    Eventually,
    Implies,
    InRegion,
    Not,
    Or,
    Predicate,
    Until,
    horizon,
)
from stlctl.spec.errors import (
    HorizonTooLongError,
    IntervalError,
    RedefinitionError,
    ShapeError,
    SpecSyntaxError,
    TypeMismatchError,
    UnitError,
    UnknownNameError,
)

BAXTER_SIGNALS = {"p": 3, "tilt": 1, "q": 7, "dq": 7}
PICK_PLACE = """\
# Baxter pick and place (paper phi_1)
const x_body  = 0.50
const h_table = -0.155
region pick   = box([0.65, 0.50, -0.12], [0.75, 0.60, -0.02])     # lower corner, upper corner
region place  = box([0.65, 0.05, -0.12], [0.75, 0.15, -0.02])
region obs    = ball([0.70, 0.325, -0.055], 0.10)                 # centre, radius

task   = F[0, 2.5s] G[0, 0.5s] (p in pick)
     and F[3s, 5.5s] G[0, 0.5s] (p in place)
     and G[0, 6s] (tilt <= 30deg)
safety = G[0, 6s] (p.x >= x_body)
     and G[0, 6s] (p.z >= h_table)
     and G[0, 6s] (p not in obs)
"""


def parse(text: str, signals=None, dt=None, **kw):  # noqa: ANN001, ANN201
    return parse_spec(text, "t.stl", signals, dt, **kw)


def test_pick_place_structure_and_horizon() -> None:
    s = parse(PICK_PLACE, BAXTER_SIGNALS, 1 / 6)
    assert s.horizon == 36
    assert isinstance(s.formula, And) and len(s.formula.children) == 6  # task and safety flattened
    f1 = s.task.children[0]
    assert isinstance(f1, Eventually) and (f1.a, f1.b) == (0, 15)
    assert isinstance(f1.child, Always) and (f1.child.a, f1.child.b) == (0, 3)
    assert isinstance(f1.child.child, InRegion) and f1.child.child.region == Box(
        "pick", (0.65, 0.50, -0.12), (0.75, 0.60, -0.02))
    f2 = s.task.children[1]
    assert (f2.a, f2.b) == (18, 33)
    tilt = s.task.children[2].child
    assert isinstance(tilt, Predicate) and tilt.op == "<="
    assert tilt.rhs.value == pytest.approx(math.radians(30))
    obs = s.safety.children[2].child
    assert obs.negated and obs.region == Ball("obs", (0.70, 0.325, -0.055), 0.10)
    assert s.signals == {"p", "tilt"}


def test_positions_are_recorded() -> None:
    s = parse(PICK_PLACE, BAXTER_SIGNALS, 1 / 6)
    f1 = s.task.children[0]
    assert (f1.pos.line, f1.pos.col) == (8, 10)
    obs = s.safety.children[2].child
    assert (obs.pos.line, obs.pos.col) == (13, 20)


def test_operator_spellings_are_equivalent() -> None:
    a = parse("task = (x > 1 and y > 2) or not (x < 0) -> F[0, 3] (y >= 1)")
    b = parse("task = (x > 1 && y > 2) || !(x < 0) => eventually[0:3] (y >= 1)")
    c = parse("task = (x > 1 & y > 2) | ! (x < 0) implies F[0,3] y >= 1")
    assert a.formula == b.formula == c.formula
    assert isinstance(a.formula, Implies) and isinstance(a.formula.lhs, Or)


def test_precedence() -> None:
    s = parse("task = not x > 1 and y > 1 U[0, 2] z > 1 or w > 1")
    f = s.formula
    assert isinstance(f, Or)
    conj = f.children[0]
    assert isinstance(conj, And) and isinstance(conj.children[0], Not)
    assert isinstance(conj.children[1], Until) and (conj.children[1].a, conj.children[1].b) == (0, 2)
    # arithmetic: unary minus below ^, * above +
    p = parse("task = G[0, 1] (-x^2 + 2 * y >= 1)").formula.child
    assert p.mu.op == "-"  # (-(x^2) + 2*y) - 1


def test_until_always_keywords_and_let() -> None:
    s = parse("let near = abs(x - 1) <= 0.1\nlet d = x - y\ntask = always[0, 4] (near until[1, 2] d > 0)")
    f = s.formula
    assert isinstance(f, Always) and isinstance(f.child, Until)
    assert horizon(f) == 6


def test_units_and_dt() -> None:
    s = parse("task = F[250ms, 1.5s] (x >= 1)", dt=0.25)
    assert (s.formula.a, s.formula.b) == (1, 6)
    s = parse("const T = 2s\ntask = G[0, T] (x >= 1)", dt=0.5)
    assert s.formula.b == 4
    with pytest.raises(UnitError, match="needs the control period"):
        parse("task = F[0, 2s] (x >= 1)")
    with pytest.raises(IntervalError, match="not a whole"):
        parse("task = F[0, 2.55s] (x >= 1)", dt=1 / 6)
    with pytest.raises(IntervalError, match="not a whole number of steps"):
        parse("task = F[0, 2.5] (x >= 1)")
    with pytest.raises(UnitError, match="interval bound"):
        parse("task = F[0, 2] (x >= 1s)", dt=0.5)


def test_constant_folding_and_vectors() -> None:
    s = parse("const c = [1, 2] * 2\nconst r = norm(c) / 2\ntask = G[0, 1] (norm(p - c) >= r)", {"p": 2})
    pred = s.formula.child
    assert pred.rhs.value == pytest.approx(math.sqrt(20) / 2)
    assert pred.lhs.args[0].rhs.values == (2.0, 4.0)


def test_components() -> None:
    s = parse("task = G[0, 1] (p.y + p[2] >= q[6])", BAXTER_SIGNALS)
    pred = s.formula.child
    assert pred.lhs.lhs.index == 1 and pred.lhs.rhs.index == 2 and pred.rhs.index == 6


@pytest.mark.parametrize("text,err,where,needle", [
    ("task = F[0, 2] (p.x > 1", SpecSyntaxError, None, "ends in the middle"),
    ("task = F (p.x > 1)", SpecSyntaxError, (1, 8), "needs a time interval"),
    ("task = F[0, 2] (p.x = 1)", SpecSyntaxError, (1, 21), "'=' is not a comparison"),
    ("task = F[0, 2] (p.x > 1) $", SpecSyntaxError, (1, 26), "unexpected character"),
    ("task = F[0, 2] (p.x > 1) y > 2", SpecSyntaxError, (1, 26), "unexpected 'y'"),
    ("task = F[0, 2] (pz > 1)", UnknownNameError, (1, 17), "unknown name 'pz'"),
    ("task = F[0, 2] (nrm(p) > 1)", UnknownNameError, (1, 17), "unknown function"),
    ("task = F[0, 2] (p in pick)", UnknownNameError, (1, 22), "unknown name 'pick'"),
    ("const a = 1\nconst a = 2\ntask = F[0, 1] p.x > a", RedefinitionError, (2, 7), "already defined"),
    ("const p = 1\ntask = F[0, 1] p > 0", RedefinitionError, (1, 7), "signal of the robot"),
    ("task = F[0,1] p.x > 0\ntask = F[0,1] p.y > 0", RedefinitionError, (2, 1), "defined twice"),
    ("task = F[3, 1] (p.x > 1)", IntervalError, (1, 9), "lower bound exceeds"),
    ("task = F[0, -1] (p.x > 1)", IntervalError, None, "negative"),
    ("task = F[0, 2] (p > 1)", ShapeError, (1, 17), "3-vector where a scalar is needed"),
    ("task = F[0, 2] (p + [1, 2] >= 0)", ShapeError, None, "cannot add"),
    ("task = F[0, 2] (p.w > 1)", ShapeError, (1, 19), "unknown component"),
    ("task = F[0, 2] (q[7] > 1)", ShapeError, None, "out of range"),
    ("task = F[0, 2] (tilt.x > 1)", ShapeError, None, "tilt is a scalar"),
    ("task = F[0, 2] (p in ball([1, 2], 0.1))", ShapeError, None, "2-dimensional"),
    ("region r = box([1, 2], [0, 3])\ntask = F[0,1] p.x > 0", ShapeError, None, "exceeds the upper"),
    ("task = F[0, 2] p.x", TypeMismatchError, None, "needs a formula"),
    ("task = F[0, 2] (p.x > 1) and 3", TypeMismatchError, None, "needs a formula"),
    ("const c = p.x\ntask = F[0,1] p.x > c", TypeMismatchError, None, "constant value"),
    ("const c = 1", TypeMismatchError, None, "neither 'task' nor 'safety'"),
])
def test_error_classes(text: str, err: type, where: tuple[int, int] | None, needle: str) -> None:
    with pytest.raises(err) as info:
        parse(text, BAXTER_SIGNALS, 0.5)
    assert needle in info.value.message
    if where is not None:
        assert (info.value.pos.line, info.value.pos.col) == where
    rendered = info.value.render()
    assert rendered.startswith("t.stl:")
    if where is not None:  # the offending line and a caret under the culprit
        line = text.splitlines()[where[0] - 1]
        assert f"{where[0]} | {line}" in rendered
        caret_line = rendered.splitlines()[3]
        assert caret_line.index("^") - caret_line.index("|") - 2 == where[1] - 1


def test_horizon_longer_than_run() -> None:
    with pytest.raises(HorizonTooLongError, match="36 steps"):
        parse(PICK_PLACE, BAXTER_SIGNALS, 1 / 6, max_steps=30)
    assert parse(PICK_PLACE, BAXTER_SIGNALS, 1 / 6, max_steps=36).horizon == 36


def test_pretty_printer_round_trips() -> None:
    for text, sig, dt in [
        (PICK_PLACE, BAXTER_SIGNALS, 1 / 6),
        ("task = not (x > 1 or y <= -2) -> (x >= 0 U[1, 3] G[0, 2] (y - 2 * x ^ 2 / 3 > 0.5))", None, None),
        ("task = F[0, 2] (-(x - y) >= -x * (y + 1)) and true", None, None),
        ("let a = x > 1\ntask = G[0,2] (a and not a -> F[0,1] a)", None, None),
        ("task = G[0, 3] (abs(x) + max(x, y, 1) - min(y, 0) + sqrt(x ^ 2) <= 4)", None, None),
    ]:
        s = parse(text, sig, dt)
        again = parse(s.to_source(), sig, dt)
        assert again.formula == s.formula, s.to_source()


def test_bool_constants_fold() -> None:
    assert parse("task = G[0, 2] (x > 1) and true").formula == parse("task = G[0, 2] (x > 1)").formula
    f = parse("task = G[0, 2] (x > 1) or true").formula
    assert f.value is True  # type: ignore[attr-defined]
