"""Spec files nobody in the repo had tried (QA pass 2): division by a constant zero, the names of
the CBF rows of ``G (a and b)``, and operators of other STL tools (rtamt, Breach, textbooks)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.spec import parse_spec
from stlctl.spec.errors import IntervalError, SafetyClassError, SpecError, SpecSyntaxError, TypeMismatchError

runner = CliRunner()


@pytest.mark.parametrize("text,where", [
    ("task = F[0, 3] (p.x / 0 >= 1)", (1, 17)),  # inf or NaN at every sample: was accepted
    ("const z = 0\ntask = F[0, 3] (p.x / z >= 1)", (2, 17)),
    ("task = F[0, 3] (norm(p / (1 - 1)) >= 1)", (1, 22)),
    ("task = true\nsafety = G[0, 9] (p.x / 0 >= 1)", (2, 19)),  # was a ZeroDivisionError traceback
])
def test_division_by_a_constant_zero_is_refused_where_it_is_written(text: str, where: tuple[int, int]) -> None:
    with pytest.raises(TypeMismatchError, match="division by zero") as info:
        parse_spec(text, "t.stl", {"p": 2})
    assert (info.value.pos.line, info.value.pos.col) == where


def test_division_by_zero_in_safety_is_one_error_line_not_a_bug(tmp_path: Path) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = F[0, 3] (x >= 1)\nsafety = G[0, 9] (x / 0 >= 1)\n")
    r = runner.invoke(app, ["check", str(spec)])
    assert r.exit_code == 1, r.output  # was 70 (ZeroDivisionError in the safety classifier)
    assert r.output.startswith(f"{spec}:2:19: error: division by zero")


def test_a_divisor_that_is_zero_for_every_signal_is_no_barrier() -> None:
    with pytest.raises(SafetyClassError, match="division by an expression that is 0 for every signal"):
        parse_spec("task = true\nsafety = G[0, 9] (p.x / (p.y - p.y) >= 1)", "t.stl", {"p": 2})


def test_each_barrier_row_of_a_conjunction_inside_g_is_named_by_its_own_predicate() -> None:
    text = ("region arena = box([0, 0], [9, 9])\ntask = true\n"
            "safety = G[0, 9] (norm(p1 - p2) >= 0.5 and p1 in arena and q.x <= 1)")
    s = parse_spec(text, "t.stl", {"p1": 2, "p2": 2, "q": 2})
    # each row was labelled with the whole 'a and b and c' (check's table, calibration.json, export)
    assert [b.label for b in s.barriers] == [
        "norm(p1 - p2) >= 0.5", "p1 in arena [0] >= 0", "p1 in arena [0] <= 9", "p1 in arena [1] >= 0",
        "p1 in arena [1] <= 9", "q.x <= 1"]
    assert [b.variables for b in s.barriers][-1] == (("q", 0),)


@pytest.mark.parametrize("text,col,word,hint", [
    ("task = historically[0:5] (x >= 3)", 8, "historically", "future-time"),
    ("task = once[0:5] (x >= 3)", 8, "once", "future-time"),
    ("task = H[0, 5] (x >= 3)", 8, "H", "future-time"),
    ("task = next (x >= 3)", 8, "next", "F[1, 1]"),
    ("task = X(x >= 3)", 8, "X", "F[1, 1]"),
    ("task = rise(x >= 3)", 8, "rise", "F[1, 1]"),
    ("task = alw_[0,5] (x > 3)", 8, "alw_", "G[a, b]"),
    ("task = ev_[0,5] (x > 3)", 8, "ev_", "F[a, b]"),
    ("task = (x >= 3) since[0:5] (y >= 1)", 17, "since", "future-time"),
    ("task = (x >= 3) R[0, 5] (y >= 1)", 17, "R", "not (not a U[s, t] not b)"),
    ("task = (x >= 3)\n  release[0:5] (y >= 1)", 3, "release", "not (not a U[s, t] not b)"),
    ("task = (x >= 3) W[0, 5] (y >= 1)", 17, "W", "G[0, t] a"),
])
def test_operators_of_other_stl_tools_are_named(text: str, col: int, word: str, hint: str) -> None:
    with pytest.raises(SpecSyntaxError) as info:  # was "unexpected ','" / "unexpected '>='" with no hint
        parse_spec(text, "t.stl")
    assert info.value.message.startswith(f"stlctl has no {word!r} operator")
    assert info.value.pos.col == col
    assert hint in info.value.hint


@pytest.mark.parametrize("text", [
    "task = F[0, 3] (X >= 1 and H >= 2 and R(1) >= 0)",  # names of signals: R( is still an unknown function
])
def test_signals_named_like_those_operators_are_still_signals(text: str) -> None:
    with pytest.raises(Exception, match="unknown function 'R'"):
        parse_spec(text, "t.stl")
    s = parse_spec("task = F[0, 3] (X >= 1 and H >= 2 and (R >= 0) U[0, 2] (W >= 1))", "t.stl")
    assert s.signals == {"X", "H", "R", "W"}


def test_a_tilde_for_not_says_what_to_write() -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec("task = G[0, 5] ~(x >= 3)", "t.stl")
    assert info.value.hint == "write 'not' for ~"


@pytest.mark.parametrize("text,where", [
    ("", (1, 1)), ("# only a comment\n", (1, 1)), ("\nconst a = 1   # a note\n\n", (2, 12)),
])
def test_a_spec_with_neither_task_nor_safety_has_a_line_and_column(tmp_path: Path, text: str, where) -> None:  # noqa: ANN001
    spec = tmp_path / "e.stl"
    spec.write_text(text)
    r = runner.invoke(app, ["check", str(spec)])
    assert r.exit_code == 1
    # was "e.stl: error: ..." with no line:col, unlike every other spec error
    assert r.output.startswith(f"{spec}:{where[0]}:{where[1]}: error: the spec defines neither 'task' nor 'safety'")


@pytest.mark.parametrize("text,col", [
    ("task = F[0, 1rad] (x >= 1)", 13),  # was F[0, 1]: an angle folds to a plain number, read as steps
    ("task = F[0deg, 3] (x >= 1)", 10),
    ("task = (x >= 1deg) U[0, 2 * 1rad] (x <= 30deg)", 29),
])
def test_an_angle_is_no_interval_bound(text: str, col: int) -> None:
    with pytest.raises(IntervalError, match=r"cannot be an angle \(deg, rad\)") as info:
        parse_spec(text, "t.stl")
    assert info.value.pos.col == col


def test_angles_outside_intervals_are_still_radians() -> None:
    s = parse_spec("task = F[0, 3] (x >= 1rad) and G[1, 2] (x <= 90deg)", "t.stl")
    assert s.text() == "F[0, 3] x >= 1 and G[1, 2] x <= 1.5707963267948966"


@pytest.mark.parametrize("text,col,message,hint", [
    ("task = F[0, 2sec] (x <= 2)", 14, "unknown unit 'sec'", "write 2s"),  # was "unexpected 'sec'" and 20 tokens
    ("task = F[0, 300 msec] (x <= 2)", 17, "unknown unit 'msec'", "write 300ms"),
    ("task = G[0, 3] (h <= 45 degrees)", 25, "unknown unit 'degrees'", "write 45deg"),
    ("task = F[0, 2 min] (x <= 2)", 15, "unknown unit 'min'", "the units are s and ms"),
    ("task = G[0, 3] (x <= 2m)", 23, "unknown unit 'm'", "plain number in SI units"),
    ("task = G[0, 3] (2 x <= 2)", 19, "unexpected 'x' after the number 2", "write 2 * x for a product"),
])
def test_a_name_after_a_number_is_called_a_unit_or_a_missing_product(text: str, col: int, message: str,
                                                                     hint: str) -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec(text, "t.stl")
    assert info.value.message == message
    assert info.value.pos.col == col
    assert hint in info.value.hint


def test_degree_sign_and_pi_say_what_to_write() -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec("task = G[0, 3] (h <= 45°)", "t.stl")
    assert info.value.hint == "write 'deg' (45deg) for °"
    with pytest.raises(SpecError) as info:
        parse_spec("task = G[0, 3] (h <= pi / 4)", "t.stl", {"h": 1})
    assert "no built-in pi: write 'const pi = 3.141592653589793'" in info.value.hint


@pytest.mark.parametrize("text,col,message,hint", [
    ("task = F[0, 3] (x >= 1) G[0, 3] (y >= 0)", 25, "unexpected 'G': two formulas need an operator between them",
     "join two formulas with 'and', 'or' or '->'"),  # was "unexpected 'G'" and a list of 20 tokens
    ("task = (x >= 1)\n  (y >= 0)", 3, "unexpected '(': two formulas need an operator", "'and', 'or' or '->'"),
    ("task = F[0, 3] (x >= 1 AND y >= 0)", 24, "unexpected 'AND': keywords are lower case", "write 'and'"),
    ("task = (x >= 1) Or (y >= 0)", 17, "unexpected 'Or': keywords are lower case", "write 'or'"),
    ("task = F[0, 3] (p notin ball([0, 0], 1))", 19, "unexpected 'notin'", "write 'not in'"),
    ("task = f[0, 3] (x >= 1)", 8, "stlctl has no 'f' operator", "F, G and U are upper case"),
    ("task = (x >= 1) u[0, 3] (y >= 1)", 17, "stlctl has no 'u' operator", "F, G and U are upper case"),
])
def test_typos_of_keywords_and_a_missing_operator_are_named(text: str, col: int, message: str, hint: str) -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec(text, "t.stl", {"x": 1, "y": 1, "p": 2})
    assert info.value.message.startswith(message)
    assert info.value.pos.col == col
    assert hint in info.value.hint


def test_a_capitalised_true_says_keywords_are_lower_case() -> None:
    with pytest.raises(SpecError) as info:
        parse_spec("task = True", "t.stl", {"x": 1})
    assert info.value.hint.startswith("keywords are lower case: write 'true'")


def test_an_implication_arrow_written_for_at_least_says_to_write_ge() -> None:
    with pytest.raises(TypeMismatchError) as info:  # was "'->' needs a formula, got a scalar" for 'x => 1'
        parse_spec("task = F[0, 3] (x => 1)", "t.stl")
    assert info.value.message == "'=>' is implication (->), and its right side is no formula"
    assert info.value.pos.col == 19
    assert info.value.hint == "for 'greater than or equal' write '>='"
    assert parse_spec("task = (x >= 1) => (y >= 1)", "t.stl").text() == "x >= 1 -> y >= 1"


@pytest.mark.parametrize("inner,label,kind", [
    ("not (p in obs)", "p not in obs", "convex quadratic"),  # was "needs a predicate, found 'not'"
    ("!(p.x >= 0.5)", "p.x < 0.5", "affine"),
    ("not (norm(p - [1, 1]) <= 0.5)", "norm(p - [1, 1]) > 0.5", "convex quadratic"),
    ("not (p not in obs)", "p in obs", "concave quadratic"),
])
def test_not_of_a_predicate_is_a_barrier_row(inner: str, label: str, kind: str) -> None:
    import torch

    from stlctl.spec.robustness import compile_formula

    s = parse_spec(f"region obs = ball([1, 1], 0.5)\ntask = true\nsafety = G[0, 3] {inner}", "t.stl", {"p": 2})
    assert [(b.label, b.kind) for b in s.barriers] == [(label, kind)]
    p = torch.randn(500, 1, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 2
    rho = compile_formula(s.safety.child).traces({"p": p})["root"][:, 0]
    assert torch.equal(s.barriers[0].value({"p": p[:, 0]}) > 0, rho > 0)  # the row has the formula's sign


def test_not_of_a_box_or_of_a_conjunction_is_still_refused_in_safety() -> None:
    with pytest.raises(SafetyClassError, match="'not in' a box"):
        parse_spec("task = true\nsafety = G[0, 3] not (p in box([0, 0], [1, 1]))", "t.stl", {"p": 2})
    with pytest.raises(SafetyClassError, match="found 'not'"):
        parse_spec("task = true\nsafety = G[0, 3] not (p.x >= 1 and p.y >= 1)", "t.stl", {"p": 2})


@pytest.mark.parametrize("inner,labels", [
    ("abs(p.x) <= 1", ["p.x <= 1", "-p.x <= 1"]),  # was "abs() is not polynomial"
    ("1.5 >= abs(p.x - p.y)", ["1.5 >= p.x - p.y", "1.5 >= -(p.x - p.y)"]),
    ("not (abs(p.y) > 2)", ["p.y <= 2", "-p.y <= 2"]),
    ("abs(p.x - 1) < 0.5 + p.y", ["p.x - 1 < 0.5 + p.y", "-(p.x - 1) < 0.5 + p.y"]),
])
def test_abs_below_a_bound_is_two_affine_rows(inner: str, labels: list[str]) -> None:
    import torch

    from stlctl.spec.robustness import compile_formula

    s = parse_spec(f"task = true\nsafety = G[0, 3] ({inner})", "t.stl", {"p": 2})
    assert [b.label for b in s.barriers] == labels and {b.kind for b in s.barriers} == {"affine"}
    p = torch.randn(500, 1, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 2
    rho = compile_formula(s.safety.child).traces({"p": p})["root"][:, 0]
    rows = torch.stack([b.value({"p": p[:, 0]}) for b in s.barriers], -1)
    torch.testing.assert_close(rows.min(-1).values, rho)  # the smaller row is the robustness itself


@pytest.mark.parametrize("inner", ["abs(p.x) >= 1", "abs(p.x) + 1 <= 2", "abs(p.x) <= abs(p.y)"])
def test_abs_that_is_no_conjunction_of_rows_is_still_refused(inner: str) -> None:
    with pytest.raises(SafetyClassError, match="abs"):
        parse_spec(f"task = true\nsafety = G[0, 3] ({inner})", "t.stl", {"p": 2})


def test_a_scalar_added_to_a_vector_says_how_to_write_it() -> None:
    with pytest.raises(SpecError, match="cannot subtract a 2-vector and a scalar") as info:
        parse_spec("const c = [2.5, 1.5]\nregion b = box(c - 0.5, c + 0.5)\ntask = F[0, 3] (p in b)", "t.stl", {"p": 2})
    assert info.value.hint.startswith("no scalar is spread over a vector: write it as a 2-vector")  # there was none


@pytest.mark.parametrize("text,line", [
    ("R = 0.5\ntask = F[0, 3] (x >= R)", 1), ("task = x >= 1\nH = 2", 2), ("AND = 1\ntask = true", 1),
    ("outside = 1\ntask = true", 1),
])
def test_a_statement_without_its_keyword_is_not_taken_for_another_tools_operator(text: str, line: int) -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec(text, "t.stl")
    assert "a statement starts with const, region, let, task or safety" in info.value.message
    assert info.value.pos.line == line


def test_every_inline_region_is_among_the_spec_regions() -> None:
    text = ("let r = box([1, 1], [2, 2])\nregion goal = ball([4.2, 1.5], 0.4)\n"
            "task = F[0, 3] (p in r) and F[0, 3] (p in ball([3, 1], 0.3)) and G[0, 3] (p not in r)\n"
            "   and F[0, 3] (p in goal)")
    s = parse_spec(text, "t.stl", {"p": 2})
    # only the first unnamed region was kept ('robots show --spec', the cycle plots and gym frames drew one)
    regions = list(s.all_regions().values())
    assert [(r.name, r.kind) for r in regions] == [("goal", "ball"), ("", "box"), ("", "ball")]
    assert parse_spec(s.to_source(), "again.stl", {"p": 2}).formula == s.formula  # inline ones still print inline
    assert s.to_source().count("region ") == 1


@pytest.mark.parametrize("inner,labels", [
    ("max(p.x, p.y) <= 1", ["p.x <= 1", "p.y <= 1"]),  # was "max() is not polynomial"
    ("1 >= max(p)", ["1 >= p.x", "1 >= p.y"]),
    ("min(p.x, 1 - p.y) > 0", ["p.x > 0", "1 - p.y > 0"]),
    ("max(abs(p.x), abs(p.y)) <= 2", ["p.x <= 2", "-p.x <= 2", "p.y <= 2", "-p.y <= 2"]),
    ("not (max(p.x, p.y) > 1)", ["p.x <= 1", "p.y <= 1"]),
])
def test_max_below_and_min_above_a_bound_are_rows(inner: str, labels: list[str]) -> None:
    import torch

    from stlctl.spec.robustness import compile_formula

    s = parse_spec(f"task = true\nsafety = G[0, 3] ({inner})", "t.stl", {"p": 2})
    assert [b.label for b in s.barriers] == labels
    p = torch.randn(500, 1, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 2
    rho = compile_formula(s.safety.child).traces({"p": p})["root"][:, 0]
    torch.testing.assert_close(torch.stack([b.value({"p": p[:, 0]}) for b in s.barriers], -1).min(-1).values, rho)


@pytest.mark.parametrize("inner", ["max(p.x, p.y) >= 1", "min(p.x, p.y) <= 1"])
def test_max_above_or_min_below_a_bound_is_still_refused(inner: str) -> None:
    with pytest.raises(SafetyClassError, match="not polynomial"):  # a disjunction
        parse_spec(f"task = true\nsafety = G[0, 3] ({inner})", "t.stl", {"p": 2})
