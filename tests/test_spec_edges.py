"""Spec-language edge cases found by a second QA pass: each test failed before its fix.

* a CSV's uneven time column (log time stamps with jitter) refused a spec in steps, which needs no dt;
* ``x ^ 0.5`` of a negative ``x``: the torch engine gives sqrt's 0, the numpy monitor gave NaN (refused);
* durations in constant arithmetic (``F[0, 2 * T]`` with ``const T = 0.5s``) were refused as "not an
  interval bound" inside an interval bound;
* a keyword where a name or operand goes was lexed as a name, so ``x >= 1 and and y >= 1`` was reported
  at ``y``, and ``x >= U`` read a signal ``U`` where ``U >= x`` could not;
* ``0 <= x <= 1``, ``<->``, ``iff``, ``xor`` got a list of every token as their hint;
* an error on a 7,700-character line printed the whole line and a caret line as long.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from stlctl.api import fastmon
from stlctl.cli import app
from stlctl.spec import parse_spec
from stlctl.spec.errors import SpecError, SpecSyntaxError, UnitError
from stlctl.spec.robustness import compile_formula

runner = CliRunner()


def _monitor(tmp_path: Path, spec: str, csv: str, *args: str) -> tuple[int, str]:
    (tmp_path / "s.stl").write_text(spec)
    (tmp_path / "t.csv").write_text(csv)
    r = runner.invoke(app, ["monitor", str(tmp_path / "s.stl"), str(tmp_path / "t.csv"), "--json", *args])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    return r.exit_code, r.output


JITTER = "time,x\n0.0,1\n0.11,2\n0.19,3\n0.3,4\n"  # 10 Hz log stamps: steps of 0.08 .. 0.11 s


@pytest.mark.parametrize("semantics", ["classical", "sound"])  # the numpy monitor and the torch engine
def test_an_uneven_time_column_is_fine_for_a_spec_in_steps(tmp_path: Path, semantics: str) -> None:
    code, out = _monitor(tmp_path, "task = F[0, 2] (x >= 3)\n", JITTER, "--semantics", semantics)
    assert code == 0, out  # was: column 'time' is not evenly spaced; cannot infer dt
    assert json.loads(out)[0]["robustness"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("semantics", ["classical", "lse"])
def test_an_uneven_time_column_is_named_when_the_spec_has_seconds(tmp_path: Path, semantics: str) -> None:
    code, out = _monitor(tmp_path, "task = F[0, 0.2s] (x >= 3)\n", JITTER, "--semantics", semantics)
    assert code == 1 and "t.csv: column 'time' is not evenly spaced" in out and "--dt" in out, out
    code, out = _monitor(tmp_path, "task = F[0, 0.2s] (x >= 3)\n", JITTER, "--semantics", semantics, "--dt", "0.1")
    assert code == 0 and json.loads(out)[0]["robustness"] == pytest.approx(0.0, abs=1e-4)  # lse: its small bias


@pytest.mark.parametrize("text", ["task = G[0, 1] (x ^ 0.5 >= 0.5)", "task = G[0, 1] (x ^ (1 / 2) >= 0.5)"])
def test_square_root_as_a_power_agrees_in_both_engines(text: str) -> None:
    f = parse_spec(text, "t.stl").formula
    x = np.array([-1.0, 4.0])  # x ^ 0.5 is sqrt(x): 0 below 0, as sqrt() in both engines
    torch_value = compile_formula(f)({"x": torch.as_tensor(x)[None, :, None]}).item()
    assert torch_value == pytest.approx(-0.5)
    assert fastmon.robustness(f, {"x": x}) == pytest.approx(torch_value)  # was NaN: "undefined" in monitor


@pytest.mark.parametrize("text,steps", [
    ("const T = 0.5s\ntask = F[T, 3 * T] (x >= 0)", (1, 3)),
    ("const T = 0.5s\nconst T2 = T * 4\ntask = F[0, T2 - T] (x >= 0)", (0, 3)),
    ("const T = 1s\ntask = G[T / 2, T + 500ms] (x >= 0)", (1, 3)),
    ("const n = 3\ntask = F[0, n * 0.5s] (x >= 0)", (0, 3)),
    ("const T = 1.5s\ntask = F[-T + 2s, T] (x >= 0)", (1, 3)),
])
def test_durations_take_constant_arithmetic_in_interval_bounds(text: str, steps: tuple[int, int]) -> None:
    f = parse_spec(text, "t.stl", dt=0.5).formula
    assert (f.a, f.b) == steps  # was: "a duration (s, ms) can only be an interval bound"


@pytest.mark.parametrize("text,where,what", [
    ("const T = 1s\ntask = F[0, T + 1] (x >= 0)", (2, 13), "cannot add a duration and a scalar"),
    ("const T = 1s\ntask = F[0, T * x] (x >= 0)", (2, 13), "only by a constant number"),
    ("const T = 1s\ntask = F[0, T * T] (x >= 0)", (2, 13), "'*' cannot take a duration and a duration"),
    ("const T = 1s\ntask = F[0, 2 / T] (x >= 0)", (2, 13), "'/' cannot take a scalar and a duration"),
    ("const T = 1s\ntask = F[0, T / 0] (x >= 0)", (2, 13), "by zero"),
    ("const T = 1s\ntask = x >= T * 2", (2, 8), "can only be an interval bound"),
])
def test_duration_arithmetic_errors_are_located(text: str, where: tuple[int, int], what: str) -> None:
    with pytest.raises(SpecError, match=what) as info:
        parse_spec(text, "t.stl", dt=0.5)
    assert (info.value.pos.line, info.value.pos.col) == where


@pytest.mark.parametrize("text,col,what", [
    ("task = x >= 1 and and y >= 1", 19, "unexpected 'and'"),  # was: unexpected 'y' at 23
    ("task = x >= 1 and or y >= 1", 19, "unexpected 'or'"),
    ("task = x >= 1 and and (y >= 1)", 19, "unexpected 'and'"),  # was: 'and(...)' read as a call
    ("task = x >= 1 or in y", 18, "unexpected 'in'"),
    ("task = and >= 1", 8, "unexpected 'and'"),  # was: a signal named 'and'
    ("task = x >= U", 13, "unexpected 'U'"),  # was: a signal U (while 'U >= x' was an error)
    ("const true = 1\ntask = x >= 0", 7, "unexpected 'true'"),  # was: a constant no formula could read
])
def test_a_keyword_is_never_a_name(text: str, col: int, what: str) -> None:
    with pytest.raises(SpecSyntaxError, match=what) as info:
        parse_spec(text, "t.stl")
    assert (info.value.pos.line, info.value.pos.col) == (1, col)
    if "U" in text or "true" in text:
        assert "is a keyword, never a name" in info.value.hint


def test_names_that_start_with_a_keyword_are_still_names() -> None:
    spec = parse_spec("task = Fx >= 0 and G_1 >= 0 and in_ >= 0 and Und >= 0 and andy >= 0 and notx >= 0", "t.stl")
    assert spec.signals == {"Fx", "G_1", "in_", "Und", "andy", "notx"}


def test_a_duration_is_still_no_value() -> None:
    with pytest.raises(UnitError, match="can only be an interval bound"):
        parse_spec("task = x >= 2s", "t.stl", dt=0.5)


@pytest.mark.parametrize("text,col,what,hint", [
    ("task = 0 <= x <= 1", 15, "comparisons do not chain", "0 <= x and x <= 1"),  # was: expected the end ...
    ("task = x >= 1 <-> y >= 1", 15, "no '<->' operator", "(a -> b) and (b -> a)"),  # was: unexpected '<'
    ("task = x >= 1 <=> y >= 1", 15, "no '<=>' operator", "(a -> b) and (b -> a)"),
    ("task = (x >= 1) iff (y >= 1)", 17, "no 'iff' operator", "(a -> b) and (b -> a)"),
    ("task = x >= 1 xor y >= 1", 15, "no 'xor' operator", "not (a and b)"),
])
def test_operators_stlctl_spells_out_are_named(text: str, col: int, what: str, hint: str) -> None:
    with pytest.raises(SpecSyntaxError, match=what) as info:
        parse_spec(text, "t.stl")
    assert (info.value.pos.line, info.value.pos.col) == (1, col) and hint in info.value.hint


def test_a_doubled_comparison_is_not_called_a_chain() -> None:
    with pytest.raises(SpecSyntaxError) as info:
        parse_spec("task = x >= >= 1", "t.stl")
    assert "chain" not in info.value.message and info.value.pos.col == 13


def test_an_error_on_a_very_long_line_shows_the_part_around_it() -> None:
    text = "task = " + " and ".join(f"x >= {i}" for i in range(600)) + " and y >= @"
    with pytest.raises(SpecError) as info:
        parse_spec(text, "t.stl")
    shown = info.value.render().split("\n")
    assert shown[0] == f"t.stl:1:{len(text)}: error: unexpected character '@'"  # the real column
    code, caret = shown[2], shown[3]  # was the whole 7,700-character line and a caret line as long
    assert len(code) < 140 and code.endswith("and y >= @") and "..." in code
    assert caret.index("^") == code.index("@")


@pytest.mark.parametrize("text,col,hint", [
    ("task = x ≥ 1", 10, "write '>=' for ≥"),  # pasted from a paper; was "check for a typo"
    ("task = x >= −1", 13, "write '-' for −"),
    ("task = x >= 1 ∧ y >= 1", 15, "write 'and' for ∧"),
    ("task = x >=\u00a01", 12, "use a plain space"),
    ("task = température >= 1", 12, "ASCII letters"),
])
def test_lookalike_characters_say_what_to_write(text: str, col: int, hint: str) -> None:
    with pytest.raises(SpecSyntaxError, match="unexpected character") as info:
        parse_spec(text, "t.stl")
    assert info.value.pos.col == col and hint in info.value.hint


def test_reading_the_time_column_as_a_signal_says_why_it_is_unknown(tmp_path: Path) -> None:
    code, out = _monitor(tmp_path, "task = t >= 0 and x >= 0\n", "t,x\n0,1\n1,2\n")
    assert code == 1 and "s.stl:1:8" in out and "unknown name 't'" in out
    assert "has a column 't', but 't' and 'time' are its time stamps" in out  # was: "(its columns): x"


def test_a_true_comparison_of_constants_beside_the_safety_conjuncts_needs_no_row() -> None:
    # 'and 1 < 2' was folded to 'true' before comparisons of constants became predicates; since then
    # it was refused as "each safety conjunct must be G[a,b] (predicate)"
    spec = parse_spec("safety = G[0, 5] (p.x <= 3) and 1 < 2", "t.stl", {"p": 2})
    assert [b.label for b in spec.barriers] == ["p.x <= 3"]
    with pytest.raises(SpecError, match="false, so safety never holds") as info:
        parse_spec("safety = G[0, 5] (p.x <= 3) and 2 < 1", "t.stl", {"p": 2})
    assert info.value.pos.col == 33


def test_a_const_named_like_a_csv_column_names_the_csv_not_a_robot(tmp_path: Path) -> None:
    code, out = _monitor(tmp_path, "const lo = 1\ntask = x >= lo\n", "x,lo\n1,2\n")
    assert code == 1 and "s.stl:1:7" in out and "'lo' is one of the signals of" in out and "t.csv" in out
    assert "robot" not in out  # was: 'lo' is a signal of the robot and cannot be redefined


@pytest.mark.parametrize("text,where,what,hint", [
    ("task = x != 1", (1, 10), "'!=' is not a comparison", "x < 1 or x > 1"),  # was: unexpected '=', expected 'in'
    ("// the goal\ntask = x >= 1", (1, 1), "unexpected '//'", "comments start with '#'"),
    ("task = x >= 1 // the goal", (1, 15), "unexpected '//'", "comments start with '#'"),  # was at the 2nd '/'
    ("task = x >= 1 /* c */", (1, 15), "unexpected '/*'", "comments start with '#'"),
    ("task = x >= 1;", (1, 14), "unexpected character ';'", "needs no ';'"),
    ("task = x >= 1\nphi = x >= 2", (2, 1), "a statement starts with const", "let phi = ..."),
])
def test_habits_of_other_languages_are_named(text: str, where: tuple[int, int], what: str, hint: str) -> None:
    with pytest.raises(SpecSyntaxError, match=re.escape(what)) as info:
        parse_spec(text, "t.stl")
    assert (info.value.pos.line, info.value.pos.col) == where and hint in info.value.hint


def test_a_vector_use_of_a_free_name_without_a_robot_says_names_are_scalars() -> None:
    with pytest.raises(SpecError, match="cannot subtract a scalar and a 2-vector") as info:
        parse_spec("task = norm(p - [1, 1]) <= 1", "t.stl")  # stlctl check planar_reach.stl, no --robot
    assert "every free name is a scalar signal (here: p)" in info.value.hint  # was no hint at all


def test_the_check_tree_shows_until_bounds_in_seconds_like_f_and_g() -> None:
    from stlctl.spec.pretty import tree_lines

    spec = parse_spec("task = (x >= 0) U[0, 1s] (y >= 1)", "t.stl", dt=0.25)
    assert tree_lines(spec.formula, 0.25)[0][1].startswith("U[0, 4] (0s..1s)")  # was "U[0, 4]" alone


@pytest.mark.parametrize("text", ["G[0, 2] (x >= 0)", "F[0, 2] (x >= 0)", "(x >= 0) U[0, 2] (x >= 1)",
                                  "G[1, 2] (x >= 0) or F[0, 1] (x <= 0)", "G[0, 3] (x >= 0 and x <= 1e308)"])
@pytest.mark.parametrize("v", [1e300, 1.7e308, -1.7e308])
def test_logsumexp_at_the_edge_of_float64_is_the_exact_value(text: str, v: float) -> None:
    """``tau * r`` overflowed float64 for |r| > 1.8e308 / tau, and ``lse`` gave NaN (qa). There the soft
    min/max is within log(n)/tau of the exact one, far below one ulp: the exact value is the answer."""
    import stlctl

    spec = stlctl.load_spec(f"task = {text}")
    sig = {"x": np.array([v, v / 2, v, -v / 3])}
    want = spec.robustness(sig)
    for tau in (0.5, 10.0, 1e3):
        got = spec.robustness(sig, semantics="lse", temperature=tau)
        assert np.isfinite(got) and got == pytest.approx(want, rel=1e-12), (tau, got, want)
    small = {"x": np.array([0.3, -0.1, 0.2, 0.05])}                       # away from the edge: unchanged
    assert spec.robustness(small, semantics="lse", temperature=10.0) != spec.robustness(small)
