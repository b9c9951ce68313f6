"""Spec files as users write them: names used before their definition, line ends other than LF,
tabs under the caret, formulas that read no signal, ``min`` of one scalar (found by QA probes)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from stlctl.api import fastmon
from stlctl.cli import app
from stlctl.spec import parse_spec
from stlctl.spec.errors import IntervalError, SpecError, UnknownNameError
from stlctl.spec.robustness import compile_formula

runner = CliRunner()


@pytest.mark.parametrize("text,signals,where,needle", [
    # without a robot the name used to become a free signal, read from a CSV column 'a'
    ("task = F[0, 3] (x >= a)\nconst a = 1", None, (1, 22), "'a' is used before its definition (line 2)"),
    ("task = F[0, 3] (x >= a)\nconst a = 1", {"x": 1}, (1, 22), "before its definition (line 2)"),
    ("task = F[0, 3] (p in r)\nregion r = box([0, 0], [1, 1])", {"p": 2}, (1, 22), "'r' is used before"),
    ("let a = a and x >= 0\ntask = a", None, (1, 9), "'a' is used inside its own definition (line 1)"),
    ("let a = b\nlet b = a\ntask = a", None, (1, 9), "'b' is used before its definition (line 2)"),
])
def test_a_name_used_before_its_definition_says_so(text: str, signals, where, needle: str) -> None:  # noqa: ANN001
    with pytest.raises(UnknownNameError) as info:
        parse_spec(text, "t.stl", signals)
    assert needle in info.value.message
    assert (info.value.pos.line, info.value.pos.col) == where


def test_a_name_defined_twice_is_still_read_from_its_first_definition() -> None:
    with pytest.raises(SpecError, match="already defined"):  # not "used before its definition"
        parse_spec("const a = 1\ntask = x > a\nconst a = 2", "t.stl")


@pytest.mark.parametrize("newline", ["\r", "\r\n"])
def test_cr_line_ends_give_real_lines(newline: str) -> None:
    text = newline.join(["const a = 1", "const b = 2", "task = F[0, 3] x >= q(1)", ""])
    with pytest.raises(UnknownNameError) as info:
        parse_spec(text, "t.stl")
    assert (info.value.pos.line, info.value.pos.col) == (3, 21)  # a CR-only file was all "line 1"
    assert "3 | task = F[0, 3] x >= q(1)\n" in info.value.render()


@pytest.mark.parametrize("odd", ["\f", "\v", "\u2028", "\x85"])
def test_a_line_break_that_the_parser_ignores_does_not_shift_the_shown_line(odd: str) -> None:
    text = f"# a{odd}comment\nconst b = 2\ntask = F[0, 3] x >= q(1)\n"
    with pytest.raises(UnknownNameError) as info:
        parse_spec(text, "t.stl")
    assert "3 | task = F[0, 3] x >= q(1)\n" in info.value.render()  # was "3 | const b = 2"


def test_the_caret_lines_up_under_tabs() -> None:
    with pytest.raises(UnknownNameError) as info:
        parse_spec("\ttask = F[0, 3]\tx >= q(1)", "t.stl")
    caret = info.value.render().splitlines()[3]
    assert caret == "  | \t" + " " * 14 + "\t" + " " * 5 + "^"


def test_seconds_beyond_any_step_count_are_an_interval_error() -> None:
    with pytest.raises(IntervalError, match="not a finite number of steps"):  # was an OverflowError message
        parse_spec("task = F[0, 1e300s] x > 0", "t.stl", dt=1e-10)
    with pytest.raises(IntervalError, match="is 6.99999 steps"):  # was "is 7 steps ..., not a whole number"
        parse_spec("task = F[0, 2.33333s] x > 0", "t.stl", dt=1 / 3)
    with pytest.raises(IntervalError, match="1,000,000,001 steps exceeds the limit of 1,000,000,000"):
        parse_spec("task = F[0, 1e9 + 1] x > 0", "t.stl")


@pytest.mark.parametrize("semantics", ["classical", "sound", "lse"])
@pytest.mark.parametrize("task,want", [("true", 1e6), ("false", -1e6), ("F[0, 3] true", 1e6),
                                       ("G[0, 2] (1 > 2)", -1.0), ("1 >= 1", 0.0)])
def test_monitor_a_formula_that_reads_no_signal(tmp_path: Path, semantics: str, task: str, want: float) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text(f"task = {task}\n")
    csv = tmp_path / "x.csv"
    csv.write_text("x\n1\n2\n3\n4\n")
    r = runner.invoke(app, ["monitor", str(spec), str(csv), "--json", "--semantics", semantics])
    assert r.exit_code == 0, r.output  # was a traceback (exit 70): no signal to take the length from
    tol = 0.2 if semantics == "lse" else 1e-9  # logsumexp over the window adds ln(3) / 10
    assert json.loads(r.output)[0]["robustness"] == pytest.approx(want, abs=tol)


def test_min_and_max_of_one_scalar_are_that_scalar() -> None:
    x = np.array([3.0, 2.0, 5.0])
    for fn in ("min", "max"):
        f = parse_spec(f"task = G[0, 2] ({fn}(x) >= 1.5)", "t.stl").formula
        assert fastmon.robustness(f, {"x": x}) == pytest.approx(0.5)
        for sem in ("classical", "sound", "lse"):  # the torch engine refused what the builder accepts
            sig = {"x": torch.as_tensor(x)[None, :, None]}
            want = 0.5 if sem == "classical" else None
            got = compile_formula(f, sem)(sig).item()
            assert got == pytest.approx(want) if want is not None else got > 0


@pytest.mark.parametrize("text,want", [
    # x = [3, 2, 5]: G[0,2] (x >= 0) is 2; a comparison of constants is its difference, as in rtamt
    ("task = G[0, 2] (x >= 0) and 1 < 2", 1.0),  # was 2: '1 < 2' folded to true (+1e6)
    ("task = G[0, 2] (x >= 0) or 2 > 5", 2.0),
    ("task = G[0, 2] (x >= 0) or 5 > 2", 3.0),  # was +1e6: 'true' absorbed the whole 'or'
    ("const a = 0.5\ntask = F[0, 2] (x > 4 and a <= 1)", 0.5),
    ("task = 2 > 5 -> x > 10", 3.0),
])
def test_a_comparison_of_constants_has_the_robustness_of_a_predicate(text: str, want: float) -> None:
    f = parse_spec(text, "t.stl").formula
    x = np.array([3.0, 2.0, 5.0])
    assert fastmon.robustness(f, {"x": x}) == pytest.approx(want)
    assert compile_formula(f)({"x": torch.as_tensor(x)[None, :, None]}).item() == pytest.approx(want)


@pytest.mark.parametrize("inner,found", [("p.x >= 0 or p.y >= 0", "found 'or'"), ("false", "found 'false'"),
                                         ("G[0, 2] (p.x >= 0)", "found a G inside the G"),
                                         ("p.x >= 0 -> p.y >= 0", "found '->'")])
def test_a_safety_conjunct_names_what_it_found_in_spec_words(inner: str, found: str) -> None:
    from stlctl.spec.errors import SafetyClassError

    with pytest.raises(SafetyClassError) as info:  # was the class name: 'found boolconst', 'found always'
        parse_spec(f"task = F[0, 3] p.x > 1\nsafety = G[0, 9] ({inner})", "t.stl", {"p": 2})
    assert info.value.message.endswith(found)


def test_check_of_a_formula_that_reads_no_signal_says_none(tmp_path: Path) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = true\n")
    r = runner.invoke(app, ["check", str(spec), "--robot", "unicycle"])
    assert r.exit_code == 0, r.output
    assert "signals: none" in r.output  # was an empty "signals: " line with a robot


@pytest.mark.parametrize("steps", ["0", "-1"])
def test_check_refuses_a_run_of_no_steps_as_usage(tmp_path: Path, steps: str) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = x > 0\n")  # horizon 0: --steps -1 passed, and G[0,3] blamed the formula
    r = runner.invoke(app, ["check", str(spec), "--steps", steps])
    assert r.exit_code == 2, r.output


@pytest.mark.parametrize("column", ["p.x", "p[0]"])
def test_a_lone_component_column_is_reported_against_the_csv(tmp_path: Path, column: str) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = G[0, 2] p.x > 0\n")
    csv = tmp_path / "t.csv"
    csv.write_text(f"{column}\n1\n2\n3\n")
    r = runner.invoke(app, ["monitor", str(spec), str(csv)])
    assert r.exit_code == 1, r.output
    # was "s.stl:1:16: error: p is a scalar; it has no component .x", though the CSV names p.x
    assert f"t.csv: {column} is the only column of 'p'" in " ".join(r.output.split())


def test_the_python_api_takes_a_formula_that_reads_no_signal(tmp_path: Path) -> None:
    import stlctl

    path = tmp_path / "s.stl"
    path.write_text("task = F[0, 2] true\n")
    spec = stlctl.load_spec(path)
    # was ValueError "no signals given": a given signal carries the batch size and length
    assert spec.robustness({"x": np.zeros(4)}) == pytest.approx(1e6)
    assert spec.robustness({"x": np.zeros((3, 4, 2))}).shape == (3,)
    assert spec.satisfied({"x": np.zeros(4)}) is True
    spec = stlctl.load_spec(path, robot="unicycle")  # states (T, 4) or (B, T, 4)
    assert spec.robustness(np.zeros((4, 4))) == pytest.approx(1e6)
    assert spec.robustness(np.zeros((2, 4, 4))).shape == (2,)


def test_a_spec_that_is_not_utf8_names_line_and_column(tmp_path: Path) -> None:
    from stlctl.spec import read_spec_text

    p = tmp_path / "s.stl"
    p.write_bytes(b"const a = 1\ntask = x > a # caf\xe9\n")
    with pytest.raises(SpecError) as info:
        read_spec_text(p)
    assert info.value.location.endswith("s.stl:2:19")  # was the file name alone
    assert "2 | task = x > a # caf\ufffd" in info.value.render()
    p.write_bytes(b"\xef\xbb\xbftask = x > 0 # caf\xe9\n")  # a byte-order mark: offsets count from the file's start
    with pytest.raises(SpecError, match=r"invalid byte 0xe9 at byte offset 21") as info:
        read_spec_text(p)  # was "invalid byte 0x63 at byte offset 18": offsets after the mark
    assert info.value.location.endswith(":1:19")
    p.write_bytes(b"task = x > 0 " + b"a" * 5000 + b"\xff\x1b[2J")
    with pytest.raises(SpecError) as info:
        read_spec_text(p)
    assert info.value.location.endswith(":1:5014")
    assert "\x1b" not in info.value.render() and len(info.value.render()) < 300  # no binary line dumped
    p.write_bytes(b"const a = 1\ntask = x > 0\x00\n")
    with pytest.raises(SpecError, match="NUL bytes") as info:
        read_spec_text(p)
    assert info.value.location.endswith(":2:13")


def test_a_csv_that_is_not_utf8_names_the_right_byte_and_line(tmp_path: Path) -> None:
    from stlctl.traces import TraceError, read_trace

    p = tmp_path / "t.csv"
    p.write_bytes(b"\xef\xbb\xbfx\n1\n\xe92\n")
    with pytest.raises(TraceError, match=r"t.csv:3: not UTF-8 text \(invalid byte 0xe9 at byte offset 7\)"):
        read_trace(p)  # was byte 0x32 at offset 4: counted after the byte-order mark


def test_a_comparison_of_constants_in_safety_needs_no_barrier_row() -> None:
    sig = {"p": 2}
    s = parse_spec("task = F[0, 3] p.x > 1\nsafety = G[0, 9] (p.x >= 0 and 2 > 1)", "t.stl", sig)
    assert [b.label for b in s.barriers] == ["p.x >= 0"]  # one row, named by its own predicate
    assert parse_spec("task = p.x > 1\nsafety = G[0, 9] (1 >= 1)", "t.stl", sig).barriers == ()
    with pytest.raises(SpecError, match="comparison of constants is false"):
        parse_spec("task = p.x > 1\nsafety = G[0, 9] (p.x >= 0 and 1 > 2)", "t.stl", sig)


# ---------------------------------------------------------------- whatever parses also evaluates
# The parser fuzz (test_fuzz_spec.py) stops at the parse; a formula the builder accepts must also
# evaluate in both engines (numpy for `monitor`, torch for training and the smooth semantics), with
# the same classical value: `min(x)` and a formula reading no signal parsed but did not evaluate.
# Text from the grammar (token soup almost never parses), with everything parenthesised.

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

PRELUDE = "const a = 0.5\nregion r = box([-1, -1], [1, 1])\nlet q = x > a\n"
_leaf = st.sampled_from(["x", "y", "p.x", "p[1]", "1", "0.5", "-2", "a", "norm(p - [1, a])", "dot(p, [1, 2])",
                         "min(p)", "max(p)"])
_expr = st.recursive(_leaf, lambda e: st.one_of(
    st.tuples(e, st.sampled_from(["+", "-", "*"]), e).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
    e.map(lambda x: f"abs({x})"), e.map(lambda x: f"min({x})"), e.map(lambda x: f"-{x}"),
    e.map(lambda x: f"({x})^2"), e.map(lambda x: f"sqrt(abs({x}))"),
    st.tuples(e, e).map(lambda t: f"max({t[0]}, {t[1]})")), max_leaves=5)
_atom = st.one_of(st.tuples(_expr, st.sampled_from([">=", ">", "<=", "<"]), _expr).map(" ".join),
                  st.sampled_from(["p in r", "p not in ball([0, 0], 1)", "true", "false", "q", "1 >= 1"]))
_iv = st.tuples(st.integers(0, 2), st.integers(0, 2)).map(lambda t: f"[{t[0]}, {t[0] + t[1]}]")
_formula = st.recursive(_atom, lambda f: st.one_of(
    f.map(lambda x: f"not ({x})"),
    st.tuples(st.sampled_from(["F", "G"]), _iv, f).map(lambda t: f"{t[0]}{t[1]} ({t[2]})"),
    st.tuples(f, st.sampled_from(["and", "or", "->"]), f).map(lambda t: f"({t[0]}) {t[1]} ({t[2]})"),
    st.tuples(f, _iv, f).map(lambda t: f"({t[0]}) U{t[1]} ({t[2]})")), max_leaves=6)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_formula, st.booleans(), st.integers(0, 2**31 - 1))
def test_whatever_parses_evaluates_alike_in_both_engines(formula: str, strict: bool, seed: int) -> None:
    text = PRELUDE + f"task = {formula}\n"
    spec = parse_spec(text, "fuzz.stl", {"x": 1, "y": 1, "p": 2}, for_filter=False)
    T = spec.horizon + 2
    rng = np.random.default_rng(seed)
    arrays = {n: rng.uniform(-2, 2, (T, 2 if n == "p" else 1)) for n in spec.signals}
    with np.errstate(all="ignore"):
        fast = fastmon.robustness(spec.formula, arrays, strict, length=T)
    tsig = {n: torch.as_tensor(v)[None] for n, v in arrays.items()} or {"": torch.zeros(1, T, 1, dtype=torch.float64)}
    for sem in ("classical", "sound", "lse"):
        with torch.no_grad():
            value = compile_formula(spec.formula, sem, strict_until=strict)(tsig).item()
        if sem == "classical":
            assert value == pytest.approx(fast, rel=1e-9, abs=1e-9, nan_ok=True), text


def test_a_file_that_ends_mid_statement_points_after_the_last_code() -> None:
    with pytest.raises(SpecError, match="ends in the middle") as info:
        parse_spec("task = F[0, 3] (x > 1   # the goal\n# a trailing comment\n\n", "t.stl")
    assert (info.value.pos.line, info.value.pos.col) == (1, 22)  # was 2:21, the end of the comment line


@pytest.mark.parametrize("header", ["p,p.x,p.y", "p.x,p.y,p", "p.x,p[0],p.y"])
def test_two_columns_for_one_signal_are_refused(tmp_path: Path, header: str) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = G[0, 1] p.x > 0\n")
    csv = tmp_path / "t.csv"
    csv.write_text(header + "\n1,1,1\n2,2,2\n")
    r = runner.invoke(app, ["monitor", str(spec), str(csv)])
    assert r.exit_code == 1, r.output  # was silent, and "p.x,p.y,p" made p a scalar (the last column won)
    assert "both give signal 'p'" in r.output
