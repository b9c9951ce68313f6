"""Limits of the spec language: nesting, size, non-finite numbers, dt, the verdict at robustness 0,
and the memory bound of long windows under the smooth semantics (issue 12)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
import torch

from stlctl.spec import budget, parse_spec
from stlctl.spec.ast import MAX_NESTING
from stlctl.spec.errors import SpecError
from stlctl.spec.parse import MAX_SPEC_CHARS
from stlctl.spec.pretty import tree_lines
from stlctl.spec.robustness import compile_formula
from stlctl.spec.verdict import satisfied

D = MAX_NESTING - 10  # a little below the limit: predicate, mu and leaves add levels
NESTED = {
    "G": "G[0,1] " * D + "x >= 0",
    "not F": "not F[0,1] " * (D // 2) + "x >= 0",
    "unary minus": "-" * D + "x >= 0",
    "sum": " + ".join(["x"] * D) + " >= 0",
    "product": "x" + " * 2" * D + " >= 0",
    "implies": "(x >= 0) -> " * D + "x >= 0",
    "and/or": "(x >= 0 and (y >= 0 or " * (D // 2) + "x >= 1" + "))" * (D // 2),
    "until": "(x >= 0 U[0,1] " * D + "x >= 1" + ")" * D,
}


def _deep_stack(k: int, fn):  # noqa: ANN001, ANN202 - runs fn with k more frames, like the CLI's own depth
    return fn() if k == 0 else _deep_stack(k - 1, fn)


@pytest.mark.parametrize("shape", list(NESTED))
def test_nesting_at_the_limit_goes_through_every_stage(shape: str) -> None:
    def run() -> None:
        s = parse_spec(f"task = {NESTED[shape]}")
        parse_spec(s.to_source())
        tree_lines(s.formula, 0.1)
        T = s.horizon + 1
        sig = {"x": torch.rand(2, T, 1, dtype=torch.float64, requires_grad=True),
               "y": torch.rand(2, T, 1, dtype=torch.float64)}
        for sem in ("classical", "sound", "lse"):
            rob = compile_formula(s.formula, sem)
            rob(sig).sum().backward()
            rob.traces(sig)
        satisfied(s.formula, sig)

    _deep_stack(150, run)


def test_safety_expression_at_the_limit_classifies() -> None:
    s = parse_spec("safety = G[0,1] (" + " + ".join(["x"] * D) + " >= 0)")
    assert len(s.barriers) == 1


@pytest.mark.parametrize("text", [
    "task = " + "G[0,1] " * 600 + "x >= 0",
    "task = " + "-" * 600 + "x >= 0",
    "task = " + " + ".join(["x"] * 2000) + " >= 0",
    "task = " + "(x >= 0 U[0,1] " * 600 + "x >= 1" + ")" * 600,
])
def test_deeper_nesting_is_a_located_error(text: str) -> None:
    with pytest.raises(SpecError, match="nests deeper than") as info:
        parse_spec(text, "deep.stl")
    assert info.value.location.startswith("deep.stl:1:")


def test_let_expansion_is_bounded() -> None:
    text = "let a0 = x\n" + "".join(f"let a{i + 1} = a{i} + a{i}\n" for i in range(60)) + "task = a60 >= 0"
    with pytest.raises(SpecError, match="nodes once its 'let' names are substituted"):
        parse_spec(text, "lets.stl")


def test_size_limit() -> None:
    text = "task = " + " and ".join(["x >= 0"] * (MAX_SPEC_CHARS // 11 + 10))
    with pytest.raises(SpecError, match="characters long"):
        parse_spec(text)


@pytest.mark.parametrize("text, needle", [
    ("task = x >= (-1) ^ 0.5", "not a real number"),
    ("task = G[0, 1e400] (x >= 0)", "too large"),
    ("task = G[0, 1e400s] (x >= 0)", "too large"),
    ("task = G[0, 1e300s] (x >= 0)", "exceeds the limit"),
    ("task = p[1e400] >= 0", "too large"),
    ("task = x >= 1e308 * 10 - 1e308 * 10", "overflows"),
    ("task = x >= nan", "finite"),
    ("task = x <= inf", "finite"),
    ("region r = box([0, 0], [1e308 * 10, 1])\ntask = [x, y] in r", "overflows"),
    ("region r = ball([0, 0], 1e400)\ntask = [x, y] in r", "too large"),
    ("task = x >= norm([1e300, 1e300]) ^ 2", "overflows"),
])
def test_non_finite_numbers_are_refused_where_they_enter(text: str, needle: str) -> None:
    with pytest.raises(SpecError, match=needle) as info:
        parse_spec(text, "n.stl", dt=0.1)
    assert info.value.location.startswith("n.stl:")


@pytest.mark.parametrize("dt", [0.0, -1.0, float("nan"), float("inf")])
def test_dt_must_be_positive_and_finite(dt: float) -> None:
    with pytest.raises(SpecError, match="positive, finite"):
        parse_spec("task = F[0, 1s] (x >= 0)", "d.stl", dt=dt)


@pytest.mark.parametrize("text, holds", [
    ("G[0,2] (x >= 0.5)", True), ("not G[0,2] (x >= 0.5)", False), ("G[0,2] (x > 0.5)", False),
    ("F[0,2] (x <= 0.5)", True), ("F[0,2] (x < 0.5)", False), ("F[0,2] (x in box([0.9], [1]))", True),
    ("G[0,2] (x not in box([0.9], [1]))", False), ("(x >= 0.5) U[0,2] (x >= 0.9)", True),
])
def test_verdict_at_robustness_zero(text: str, holds: bool) -> None:
    x = torch.tensor([0.5, 0.7, 0.9], dtype=torch.float64).reshape(1, 3, 1)
    f = parse_spec(f"task = {text}").formula
    assert float(compile_formula(f)({"x": x})[0]) == 0.0
    assert bool(satisfied(f, {"x": x})[0]) is holds


@pytest.mark.parametrize("sem", ["sound", "lse"])
@pytest.mark.parametrize("text", ["G[0,40] F[3,60] (x >= 0.5)", "(x >= 0.1) U[2,50] (x >= 0.9)"])
def test_chunked_windows_equal_one_shot_and_bound_each_call(monkeypatch, sem: str, text: str) -> None:
    f = parse_spec(f"task = {text}").formula
    sig = {"x": torch.rand(3, 200, 1, dtype=torch.float64)}
    with torch.no_grad():
        one_shot = compile_formula(f, sem).traces(sig)
    calls: list[tuple[int, int, int]] = []  # (entries per chunk, entries per step, entries in all)
    real = budget.chunked

    def spy(fn, n, per_step, grad):  # noqa: ANN001, ANN202 - records the steps each real call covers
        def block(lo: int, hi: int):  # noqa: ANN202
            calls.append(((hi - lo) * per_step, per_step, n * per_step))
            return fn(lo, hi)

        return real(block, n, per_step, grad)

    monkeypatch.setattr(budget, "CHUNK_ENTRIES", 2000)
    monkeypatch.setattr("stlctl.spec.operators.chunked", spy)
    with torch.no_grad():
        chunked = compile_formula(f, sem).traces(sig)
    assert any(total > 2000 for _, _, total in calls)  # some node was split into chunks
    assert all(chunk <= max(2000, step) for chunk, step, _ in calls)  # each call within the bound
    for key, value in one_shot.items():
        torch.testing.assert_close(chunked[key], value, rtol=1e-12, atol=1e-12)


def test_long_window_refused_before_allocating() -> None:
    """G[0,1e5] F[0,1e5] on 200,001 samples (80 GB under sound) is refused with the estimate, in
    a fresh process whose peak memory stays near its baseline."""
    code = textwrap.dedent("""
        import resource, torch
        from stlctl.spec import parse_spec
        from stlctl.spec.budget import WindowTooLargeError
        from stlctl.spec.robustness import compile_formula
        for text in ("G[0,100000] F[0,100000] (x >= 0.5)", "(x >= 0) U[0,100000] (x >= 0.5)"):
            f = parse_spec("task = " + text).formula
            x = torch.rand(1, 200001, 1, dtype=torch.float64)
            base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            try:
                compile_formula(f, "sound")({"x": x})
                raise SystemExit("not refused")
            except WindowTooLargeError as exc:
                assert "GB" in str(exc) and "classical" in str(exc), exc
            grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base
            assert grown < 100_000, grown  # KiB
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr


def test_chunked_evaluation_memory_is_bounded() -> None:
    """4 M window entries under sound without gradients, in chunks of 2^19: the peak grows by far
    less than the one-shot 190 MB."""
    code = textwrap.dedent("""
        import resource, torch
        from stlctl.spec import budget, parse_spec
        from stlctl.spec.robustness import compile_formula
        budget.CHUNK_ENTRIES = 2**19
        f = parse_spec("task = G[0,2000] F[0,2000] (x >= 0.5)").formula
        x = torch.rand(1, 4001, 1, dtype=torch.float64)
        base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with torch.no_grad():
            compile_formula(f, "sound")({"x": x})
        print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) // 1024)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    grown_mb = int(r.stdout.split()[-1])
    one_shot_mb = budget.estimate_bytes(2001 * 2001, torch.float64) / 2**20
    assert grown_mb < 80 < one_shot_mb, (grown_mb, one_shot_mb)


