"""Fuzzing the spec parser (issue 12): any text either parses or raises SpecError, nothing else.

Two generators: token soup drawn from the language's own vocabulary (so many inputs get deep into
the builder: folding, shapes, intervals, regions, lets), and arbitrary Unicode text.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlctl.spec import parse_spec
from stlctl.spec.errors import SpecError

TOKENS = [
    "task", "safety", "const", "let", "region", "=", "(", ")", "[", "]", ",", ":", ".", "+", "-", "*", "/",
    "^", "**", ">=", "<=", ">", "<", "and", "or", "not", "->", "in", "not in", "U", "F", "G", "true", "false",
    "x", "y", "p", "q", "a", "b", "goal", "nan", "inf", "p.x", "p.y", "p.z", "p[0]", "p[7]", "norm", "dot",
    "abs", "sqrt", "min", "max", "box", "ball", "0", "1", "2", "0.5", "-1", "1e400", "1e308", "1e-320", "3s",
    "250ms", "90deg", "1e400s", "\n", "#", "1e9", "1e10",
]
STATEMENTS = st.sampled_from([
    "task = ", "safety = ", "const a = ", "let b = ", "region goal = ", "task = F[0, 1s] ", "safety = G[0, 3] ",
])
SIGNALS = st.sampled_from([None, {"x": 1, "y": 1, "p": 2}, {"x": 1, "p": 3, "q": 3}])
DT = st.sampled_from([None, 0.1, 0.25, 1.0])


def _parse(text: str, signals: dict[str, int] | None, dt: float | None) -> None:
    try:
        spec = parse_spec(text, "fuzz.stl", signals, dt)
    except SpecError as exc:
        assert exc.render().startswith("fuzz.stl")
        return
    parse_spec(spec.to_source(), "again.stl", signals, None)  # the checked spec prints re-parseably


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(STATEMENTS, st.lists(st.sampled_from(TOKENS), max_size=14)), min_size=1, max_size=4),
       SIGNALS, DT)
def test_token_soup_parses_or_raises_spec_error(parts: list, signals: dict[str, int] | None,
                                                dt: float | None) -> None:
    text = "\n".join(head + " ".join(toks) for head, toks in parts)
    _parse(text, signals, dt)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=80), SIGNALS, DT)
def test_arbitrary_text_parses_or_raises_spec_error(text: str, signals: dict[str, int] | None,
                                                    dt: float | None) -> None:
    _parse("task = " + text, signals, dt)
    _parse(text, signals, dt)


NUMBER = st.one_of(st.integers(-5, 5).map(str), st.sampled_from(["0.5", "1e400", "1e308", "2.5s", "300ms", "1e12"]),
                   st.floats(allow_nan=False, allow_infinity=False, width=64).map(lambda v: repr(abs(v))))
EXPR = st.recursive(
    st.one_of(NUMBER, st.sampled_from(["x", "y", "p.x", "p[1]", "norm(p)", "dot(p, p)"])),
    lambda e: st.one_of(st.tuples(e, st.sampled_from(["+", "-", "*", "/", "^"]), e).map(" ".join),
                        e.map(lambda s: f"-({s})"), e.map(lambda s: f"abs({s})"),
                        st.tuples(e, e).map(lambda t: f"min({t[0]}, {t[1]})")),
    max_leaves=6)
ATOM = st.one_of(st.tuples(EXPR, st.sampled_from([">=", "<=", ">", "<"]), EXPR).map(" ".join),
                 st.sampled_from(["p in box([0, 0], [1, 1])", "p not in ball([0, 0], 0.5)", "true", "false"]))
FORMULA = st.recursive(
    ATOM,
    lambda f: st.one_of(
        st.tuples(st.sampled_from(["F", "G"]), NUMBER, NUMBER, f).map(lambda t: f"{t[0]}[{t[1]}, {t[2]}] ({t[3]})"),
        st.tuples(f, NUMBER, NUMBER, f).map(lambda t: f"({t[0]}) U[{t[1]}, {t[2]}] ({t[3]})"),
        st.tuples(f, st.sampled_from(["and", "or", "->"]), f).map(lambda t: f"({t[0]}) {t[1]} ({t[2]})"),
        f.map(lambda s: f"not ({s})")),
    max_leaves=5)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(FORMULA, FORMULA, DT)
def test_generated_formulas_parse_or_raise_spec_error(task: str, safety: str, dt: float | None) -> None:
    _parse(f"task = {task}\nsafety = G[0, 2] ({safety})", {"x": 1, "y": 1, "p": 2}, dt)
    _parse(f"task = {task}", None if "p" in task else {"x": 1, "y": 1}, dt)
