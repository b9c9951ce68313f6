"""The public Python API: ``stlctl.load_spec`` / ``Spec`` on numpy and torch, the docs' examples."""

from __future__ import annotations

import doctest
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import robustness_helpers as H
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import stlctl
from stlctl.api import fastmon
from stlctl.spec import ast as A
from stlctl.spec.robustness import compile_formula

REPO = Path(__file__).resolve().parents[1]
REACH = "region goal = ball([1, 0], 0.5)\ntask = F[0, 4] (p in goal)\nsafety = G[0, 4] (p.y <= 1)"


def _engine(spec: stlctl.Spec, sig: dict[str, np.ndarray], semantics: str = "classical") -> np.ndarray:
    rob = compile_formula(spec.core.formula, semantics)
    t = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in sig.items()}
    return rob(t).detach().numpy()


def test_shapes_and_kinds_follow_the_input() -> None:
    spec = stlctl.load_spec(REACH, signals={"p": 2})
    assert spec.signals == {"p": 2} and spec.horizon == 4
    rng = np.random.default_rng(0)
    batch = rng.normal(size=(5, 6, 2))
    ref = _engine(spec, {"p": batch})
    one = spec.robustness(batch[2])                       # (T, d), the spec's only signal
    assert isinstance(one, float) and one == pytest.approx(ref[2], abs=1e-12)
    many = spec.robustness({"p": batch})                  # (B, T, d)
    assert isinstance(many, np.ndarray) and many.shape == (5,)
    np.testing.assert_allclose(many, ref, atol=1e-12)
    # torch in, torch out, with gradients
    x = torch.tensor(batch, requires_grad=True)
    r = spec.robustness(x, semantics="sound")
    assert isinstance(r, torch.Tensor) and r.shape == (5,)
    r.sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    np.testing.assert_allclose(r.detach().numpy(), _engine(spec, {"p": batch}, "sound"), atol=1e-9)
    x1 = torch.tensor(batch[0], dtype=torch.float32)
    assert spec.robustness(x1).shape == ()


def test_scalar_signals_and_several_signals() -> None:
    spec = stlctl.load_spec("task = F[0, 2] (x >= 1) and G[0, 2] (y <= 0)")
    x, y = np.array([0.0, 2.0, 0.0]), np.array([-1.0, -0.5, -2.0])
    assert spec.robustness({"x": x, "y": y}) == pytest.approx(0.5)
    with pytest.raises(stlctl.SignalShapeError, match="reads 2 signals"):
        spec.robustness(x)
    with pytest.raises(stlctl.SignalShapeError, match="missing signal"):
        spec.robustness({"x": x})
    with pytest.raises(stlctl.SignalShapeError, match="needs 3 samples; got 2"):
        spec.robustness({"x": x[:2], "y": y[:2]})
    with pytest.raises(stlctl.SignalShapeError, match="mix numpy"):
        spec.robustness({"x": x, "y": torch.tensor(y)})
    tr = spec.trace({"x": np.r_[x, 5.0, 5.0], "y": np.r_[y, -1.0, -1.0]})
    assert tr.shape == (3,)
    assert tr[0] == pytest.approx(0.5) and tr[2] == pytest.approx(1.0)


def test_satisfied_at_equality_follows_the_comparison() -> None:
    ge = stlctl.load_spec("task = G[0, 1] (x >= 1)")
    gt = stlctl.load_spec("task = G[0, 1] (x > 1)")
    touch = np.array([1.0, 1.0])
    assert ge.robustness(touch) == 0.0 and gt.robustness(touch) == 0.0
    assert ge.satisfied(touch) is True
    assert gt.satisfied(touch) is False
    neg = stlctl.load_spec("task = not (x >= 1)")
    assert neg.satisfied(np.array([1.0])) is False and neg.satisfied(np.array([0.5])) is True
    batch = np.array([[[1.0], [1.0]], [[1.0], [0.5]], [[2.0], [3.0]]])
    np.testing.assert_array_equal(ge.satisfied(batch), [True, False, True])


def test_any_formula_can_be_monitored() -> None:
    """'not in' a box is no barrier, but it is a perfectly good formula to monitor."""
    spec = stlctl.load_spec("region obs = box([0, 0], [1, 1])\nsafety = G[0, 2] (p not in obs)", signals={"p": 2})
    outside = np.array([[2.0, 2.0], [1.5, 0.5], [-1.0, 0.5]])
    assert spec.robustness(outside) == pytest.approx(0.5)
    assert spec.satisfied(outside) is True
    on_edge = outside.copy()
    on_edge[1] = [1.0, 0.5]                               # the closed box's boundary is "in"
    assert spec.robustness(on_edge) == 0.0 and spec.satisfied(on_edge) is False


def test_packaged_spec_by_name_with_robot_states() -> None:
    spec = stlctl.load_spec("point_mass_reach", robot="point_mass")
    assert spec.dt == 0.25 and spec.horizon == 20 and set(spec.signals) == {"p"}
    states = np.zeros((21, 4))
    states[:, 0] = np.linspace(-1.4, 1.2, 21)
    states[:, 1] = 0.6                                    # pass north of the obstacle disc
    states[10:, 0], states[10:, 1] = 1.2, 0.0             # then sit in the goal
    r = spec.robustness(states[:, :2])
    assert r > 0 and spec.satisfied(states[:, :2]) is True
    robot = stlctl.load_robot("point_mass")
    spec2 = stlctl.load_spec("point_mass_reach", robot=robot)
    assert spec2.robustness(states[:, :2]) == r
    # docs/api.md: with a robot a single array may be the robot's states (T, n), also for a spec of one
    # signal (it was taken as that signal and refused: "p has 2 components, the array has 4")
    assert spec.robustness(states) == r and spec.satisfied(states) is True
    np.testing.assert_array_equal(spec.robustness(np.stack([states, states])), [r, r])
    assert spec.trace(states).shape == (1,)


def test_bad_spec_names_are_user_errors() -> None:
    with pytest.raises(stlctl.UserError, match="no such spec: nope"):
        stlctl.load_spec("nope")


def test_unreadable_spec_files_are_user_errors(tmp_path: Path) -> None:
    """A binary file or a folder given to load_spec: the CLI's located messages (it was a UnicodeDecodeError)."""
    (tmp_path / "bin.stl").write_bytes(b"\x80\x81task = x >= 1\n")
    for arg in (tmp_path / "bin.stl", str(tmp_path / "bin.stl")):
        with pytest.raises(stlctl.UserError, match="bin.stl:1:1: error: not UTF-8 text"):
            stlctl.load_spec(arg)
    with pytest.raises(stlctl.UserError, match="is a directory, not a spec file"):
        stlctl.load_spec(tmp_path)


def test_wrong_kinds_of_arguments_are_clear_user_errors() -> None:
    """Strings, ragged lists, None, complex or non-finite signals, and arguments of the wrong type are
    UserErrors that say what was expected (not numpy's, torch's or pathlib's own exception)."""
    spec = stlctl.load_spec("task = F[0, 3] (x >= 1)")
    vec = stlctl.load_spec(REACH, signals={"p": 2})
    bad_signals = [(spec, "abcd", "real numbers"), (spec, {"x": None}, "real numbers"),
                   (spec, np.array([object()] * 4), "real numbers"), (vec, [[0, 0], [1]] * 3, "real numbers"),
                   (spec, np.array([1j] * 4), "real"), (spec, np.array([0.0, np.nan, 1.0, 2.0]), "NaN"),
                   (spec, torch.tensor([0.0, float("inf"), 1.0, 2.0]), "NaN or infinite"),
                   (vec, [[0.0, 0.0, 0.0]] * 5, r"the array has 3 \(shape \(5, 3\)\)")]
    for sp, sig, match in bad_signals:
        with pytest.raises(stlctl.SignalShapeError, match=match):
            sp.robustness(sig)
    with pytest.raises(TypeError, match="nu and temperature must be numbers"):
        spec.robustness(np.zeros(4), semantics="sound", nu="x")
    for arg in (3, None, b"task = x >= 1"):
        with pytest.raises(stlctl.UserError, match="load_spec: expected a path"):
            stlctl.load_spec(arg)  # type: ignore[arg-type]
        assert issubclass(type(pytest.raises(TypeError, stlctl.load_spec, arg).value), stlctl.UserError)
    for signals in ({"p": "2"}, {"p": 0}, ["p"]):
        with pytest.raises(stlctl.UserError, match="signals must map names to dimensions"):
            stlctl.load_spec("task = p.x >= 1", signals=signals)  # type: ignore[arg-type]
    assert stlctl.load_spec("task = p.x >= 1", signals={"p": np.int64(2)}).signals == {"p": 2}
    with pytest.raises(stlctl.UserError, match="neither 'task' nor 'safety'"):
        stlctl.load_spec("")                                # blank text, not the current directory
    for bad in (stlctl.load_robot, lambda a: stlctl.load_spec("task = x >= 1", robot=a), stlctl.Controller.load):
        with pytest.raises(stlctl.UserError, match="got int"):
            bad(3)


def test_import_stlctl_is_lazy() -> None:
    code = "import sys, stlctl; print('torch' in sys.modules, stlctl.__version__)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.split()[0] == "False", res.stdout + res.stderr
    assert "load_spec" in dir(stlctl) and "Controller" in stlctl.__all__
    with pytest.raises(AttributeError):
        stlctl.no_such_thing  # noqa: B018


def test_documented_submodules_after_import_stlctl() -> None:
    """docs/api.md's ``stlctl.export.export_run`` and robots.md's ``stlctl.gym.make`` after a plain
    ``import stlctl`` (it was an AttributeError); reaching the exporter imports no torch."""
    code = ("import sys, stlctl; print(stlctl.export.export_run.__name__, 'torch' in sys.modules, "
            "stlctl.gym.make.__name__, 'export' in dir(stlctl))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["export_run", "False", "make", "True"], res.stdout


@pytest.mark.parametrize("module", ["stlctl.api.spec_api", "stlctl.api.fastmon", "stlctl.api.jsonout",
                                    "stlctl.resources"])
def test_module_doctests(module: str) -> None:
    mod = __import__(module, fromlist=["_"])
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0


@pytest.mark.parametrize("doc", ["docs/api.md", "README.md"])
def test_docs_examples_run(doc: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The ``>>>`` examples of docs/api.md and of the README's "Use from Python" section."""
    monkeypatch.chdir(REPO)
    text = (REPO / doc).read_text()
    if doc == "README.md":
        text = text.split("## Use from Python", 1)[1].split("\n## ", 1)[0]
    test = doctest.DocTestParser().get_doctest(text, {}, doc, doc, 0)
    assert len(test.examples) >= 3, f"{doc}: no examples found"
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    runner.run(test)
    assert runner.failures == 0


# ---------------------------------------------------------------- the numpy monitor and the verdict


@settings(max_examples=150, deadline=None)
@given(f=H.formulas(depth=3, consts_ok=True), strict=st.booleans(), data=st.data())
def test_numpy_monitor_equals_the_torch_engine(f: A.Formula, strict: bool, data: st.DataObject) -> None:
    T1 = A.horizon(f) + 1 + data.draw(st.integers(0, 3))
    sig = H.row(data.draw(H.signal_arrays(T1)), 0)
    rob = compile_formula(f, "classical", strict_until=strict)
    ref = rob.traces(H.to_torch({k: v[None] for k, v in sig.items()}))["root"][0].numpy()
    got = fastmon.trace(f, sig, strict)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert fastmon.robustness(f, sig, strict) == pytest.approx(float(ref[0]), abs=1e-12)


@pytest.mark.parametrize("spec_name", ["examples/temperature", "examples/planar_reach"])
def test_numpy_monitor_on_the_example_traces(spec_name: str) -> None:
    from stlctl.monitor import monitor_traces
    from stlctl.resources import find_spec
    from stlctl.spec import parse_spec
    from stlctl.traces import read_trace, signal_dims_of, signals_from_columns

    path = find_spec(spec_name)
    csvs = sorted(path.parent.glob("heater_*.csv" if "temperature" in spec_name else "planar_*.csv"))
    assert csvs
    for res in monitor_traces(path, csvs):
        tr = read_trace(res.path)
        dims = signal_dims_of(tr)
        spec = parse_spec(path.read_text(), str(path), dims, tr.time_step(), for_filter=False)
        sig = {k: v[0].numpy() for k, v in signals_from_columns(tr, dims, torch.float64).items()}
        assert fastmon.robustness(spec.formula, sig) == pytest.approx(res.robustness, abs=1e-12)


def test_start_violations_name_the_conjunct_and_the_share(tmp_path: Path) -> None:
    from stlctl.api.authoring import sample_starts, start_violations
    from stlctl.spec import load_spec as core_load

    robot = stlctl.load_robot("point_mass")           # starts: px in [-1.6, -1.2], py in [-0.4, 0.4]
    spec_file = tmp_path / "wrong_start.stl"
    spec_file.write_text("region goal = ball([1.2, 0], 0.3)\n"
                         "task = F[0, 4s] (p in goal) and (p.y >= 0)\n"
                         "safety = G[0, 5s] (p.x >= -1.5) and G[1s, 5s] (p.x >= -1.0) and G[0, 5s] (p.y <= 1)\n")
    spec = core_load(spec_file, robot)
    starts = sample_starts(robot, 1000, seed=0)
    found = {v.text: v for v in start_violations(spec, robot, starts=starts)}
    # p.x >= -1.5 fails from px < -1.5: a quarter of the uniform start box
    expect_x = float((starts[:, 0] < -1.5).mean())
    assert found["G[0, 5s] (p.x >= -1.5)"].fraction == pytest.approx(expect_x)
    assert 0.15 < expect_x < 0.35
    assert found["p.y >= 0"].fraction == pytest.approx(float((starts[:, 1] < 0).mean()))
    assert found["p.y >= 0"].part == "task"
    # a window that starts later, an eventually, and a constraint every start meets: not reported
    assert set(found) == {"G[0, 5s] (p.x >= -1.5)", "p.y >= 0"}
    msg = found["G[0, 5s] (p.x >= -1.5)"].message()
    assert msg.startswith("G[0, 5s] (p.x >= -1.5) is violated at t = 0 from ") and "% of initial states" in msg
