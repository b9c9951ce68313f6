"""``stlctl export``: the exported runtime gives the package's controls without torch or stlctl.

A real (tiny) point-mass run is trained once for the module; the exported controller is run in a
subprocess in which ``import torch`` (and ``import stlctl``) fail, on 200 states, with and without
the filter, and must agree with :class:`stlctl.Controller` to 1e-6.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stlctl
from stlctl.export import RUNTIME, ExportError, export_run
from stlctl.resources import find_spec

TINY = ["--set", "n_init_runs=8", "--set", "runs_per_cycle=2", "--set", "eval_episodes=2",
        "--set", "model.max_epochs=5", "--set", "policy.layers=2", "--set", "policy.width=16",
        "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=5", "--set", "improve.min_iterations=1",
        "--set", "improve.val_size=8", "--set", "improve.val_every=1"]
BLOCKED = """
import sys, json
import numpy as np
for name in ("torch", "stlctl", "pybullet", "cvxpy"):
    sys.modules[name] = None          # any import of these now raises ImportError
sys.path.insert(0, sys.argv[1])
from stlctl_controller import Controller
c = Controller.load(sys.argv[1])
states = np.load(sys.argv[2])
out = {}
for use in (True, False):
    us, modified = [], 0
    for ep in states:
        c.reset(seed=7)
        for x in ep:
            us.append(c.act(x, filter=use))
            modified += bool(c.last_info["modified"])
    out[str(use)] = {"u": np.array(us).tolist(), "modified": modified}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("export") / "run"
    cmd = [sys.executable, "-m", "stlctl", "train", str(find_spec("point_mass_reach")), "--robot", "point_mass",
           "--run", str(run), "--cycles", "1", "--seed", "0", *TINY]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return run


def _bench_states(runs: int, robot: str, seed: int = 0) -> np.ndarray:
    """The states ``benchmarks/export.py`` times, so the parity test and the latency table share them:
    for the point mass, runs from the start region straight at the obstacle disc and through it (the
    filter's rows are active and some controls must be corrected); for Baxter, the robot's starts
    with the joints wandering off."""
    import importlib.util

    bench_file = Path(__file__).parents[1] / "benchmarks" / "export.py"
    spec = importlib.util.spec_from_file_location("bench_export", bench_file)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench.states(runs, robot, seed)


def _in_package(ctrl: stlctl.Controller, states: np.ndarray, use: bool) -> tuple[np.ndarray, int]:
    us, modified = [], 0
    for ep in states:
        ctrl.reset(seed=7)
        for x in ep:
            us.append(ctrl.act(x, filter=use))
            modified += bool(ctrl.last_info["modified"])
    return np.array(us), modified


def test_exported_controls_equal_the_package_without_torch(run_dir: Path, tmp_path: Path) -> None:
    out = export_run(run_dir, tmp_path / "ctrl")
    assert {RUNTIME, "_qp.py", "_polish.py", "controller.npz", "controller.json"} <= {p.name for p in out.iterdir()}
    meta = json.loads((out / "controller.json").read_text())
    assert meta["robot"] == "point_mass" and meta["cycle"] == 1 and meta["filter"]["R"] > 0
    # cycle 1's filter predicts with the mean of its ensemble (cbf.ensemble = 5): all of it is exported
    assert len(meta["model"]["ensemble"]) == 5
    states = _bench_states(10, "point_mass", 3)  # 10 runs of 20 states
    assert states.shape[:2] == (10, 20)
    np.save(tmp_path / "states.npy", states)
    res = subprocess.run([sys.executable, "-c", BLOCKED, str(out), str(tmp_path / "states.npy")],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout)
    ctrl = stlctl.Controller.load(run_dir)
    for use in (True, False):
        ref, modified = _in_package(ctrl, states, use)
        exp = np.array(got[str(use)]["u"])
        assert exp.shape == (200, 2)
        np.testing.assert_allclose(exp, ref, rtol=0, atol=1e-6)
        assert got[str(use)]["modified"] == modified
        if use:
            assert modified > 0, "the filter never corrected a control: the QP path was not compared"
        else:
            assert modified == 0
    # the filter changed something, so the two passes differ
    assert np.abs(np.array(got["True"]["u"]) - np.array(got["False"]["u"])).max() > 1e-3


def test_cycle_choice_and_errors(run_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(stlctl.UserError, match="cycle 5 has no policy"):
        export_run(run_dir, tmp_path / "x", cycle=5)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(ExportError, match="not an exported controller"):
        export_run(run_dir, tmp_path / "busy")
    # exporting again into the same directory replaces the export
    export_run(run_dir, tmp_path / "again", cycle=1)
    export_run(run_dir, tmp_path / "again", cycle=1)
    (tmp_path / "a_file").write_text("mine")  # --out naming a file, or a path through one: a message, not exit 70
    for out in (tmp_path / "a_file", tmp_path / "a_file" / "sub"):
        with pytest.raises(ExportError, match="not a directory|cannot create"):
            export_run(run_dir, out)
    assert (tmp_path / "a_file").read_text() == "mine"
    with pytest.raises(stlctl.UserError, match="run_dir must be a str or Path"):
        export_run(None, tmp_path / "y")  # type: ignore[arg-type]


def test_controller_arguments_of_the_wrong_kind(run_dir: Path) -> None:
    """Controller.load / act / reset with a wrong argument: a UserError saying what was expected."""
    for cycle in ("1", 1.5, True):
        with pytest.raises(stlctl.UserError, match="cycle must be an int or None"):
            stlctl.Controller.load(run_dir, cycle)  # type: ignore[arg-type]
    ctrl = stlctl.Controller.load(run_dir)
    for seed in ("a", -1, None):
        with pytest.raises(stlctl.UserError, match="seed must be an int >= 0"):
            ctrl.reset(seed)  # type: ignore[arg-type]
    ctrl.reset()
    for x in ("abc", {"a": 1}, None, [0.0] * (ctrl.n_state + 1)):
        with pytest.raises(stlctl.UserError, match=f"expected a (finite )?state of {ctrl.n_state} numbers"):
            ctrl.act(x)
    import torch

    x = np.linspace(-0.5, 0.5, ctrl.n_state)
    u_grad = ctrl.act(torch.tensor(x, requires_grad=True))  # a tensor that requires grad is a state too
    ctrl.reset()
    np.testing.assert_array_equal(u_grad, ctrl.act(x))


def test_the_exported_runtime_says_what_a_state_is(run_dir: Path, tmp_path: Path) -> None:
    """As Controller.act: None was "got [nan]", a text numpy's "could not convert string to float", a
    torch tensor that requires grad a RuntimeError."""
    import torch

    out = tmp_path / "exp_args"
    export_run(run_dir, out)
    sys.path.insert(0, str(out))
    try:
        from stlctl_controller import Controller
    finally:
        sys.path.remove(str(out))
    sys.modules.pop("stlctl_controller", None)
    c = Controller.load(out)
    c.reset()
    for x in ("abc", {"a": 1}, None):
        with pytest.raises(ValueError, match=rf"act: expected a state of {c.n_state} numbers, got "):
            c.act(x)
    x = np.linspace(-0.5, 0.5, c.n_state)
    u_grad = c.act(torch.tensor(x, requires_grad=True))
    for seed in ("a", -1, None, 1.5, True):
        with pytest.raises(ValueError, match="reset: seed must be an int >= 0"):
            c.reset(seed)
    c.reset(np.int64(0))
    np.testing.assert_array_equal(u_grad, c.act(x))


def test_export_command(run_dir: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from stlctl.cli import app

    res = CliRunner().invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "c"), "--cycle", "1"])
    assert res.exit_code == 0, res.output
    assert "numpy and clarabel only" in res.output
    assert (tmp_path / "c" / RUNTIME).is_file()
    res = CliRunner().invoke(app, ["export", str(run_dir), "--out", str(tmp_path / "d"), "--cycle", "9"])
    assert res.exit_code == 1 and "cycle 9 has no policy" in res.output


def test_signals_that_are_not_affine_are_refused() -> None:
    import torch

    from stlctl.export.writer import _linear_signals

    class Lin:  # the part of the filter's SignalLinearizer the exporter reads
        vars = (("p", 0), ("p", 1))

        def __init__(self, h) -> None:  # noqa: ANN001
            self.h = h

    class Filt:
        def __init__(self, h) -> None:  # noqa: ANN001
            self.lin = Lin(h)

    S, s0 = _linear_signals(Filt(lambda X: X[:, :2] * 2.0 + torch.tensor([1.0, -3.0], dtype=X.dtype)), 4)
    np.testing.assert_allclose(S, [[2, 0, 0, 0], [0, 2, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(s0, [1.0, -3.0], atol=1e-12)
    with pytest.raises(ExportError, match="p are not affine in the state"):
        _linear_signals(Filt(lambda X: torch.stack([torch.cos(X[:, 0]), X[:, 1]], -1)), 4)


def test_an_affine_signal_computed_in_float32_is_affine() -> None:
    """A user's map ``s[..., :2].float()`` is affine to float32 rounding: it was refused as "not affine"
    by both the one-matrix path and the per-signal fit (qa_robots); a float32 cos still is refused."""
    import torch

    from stlctl.export.writer import _affine_fit, _linear_signals

    class Filt:
        def __init__(self, h) -> None:  # noqa: ANN001
            self.lin = type("Lin", (), {"vars": (("p", 0), ("p", 1)), "h": staticmethod(h)})()

    S, s0 = _linear_signals(Filt(lambda X: (3.0 * X[:, :2] + 0.5).float()), 4)
    np.testing.assert_allclose(S, [[3, 0, 0, 0], [0, 3, 0, 0]], atol=1e-5)
    np.testing.assert_allclose(s0, [0.5, 0.5], atol=1e-5)
    fit = _affine_fit(lambda X: X[..., 1:2].float() - 2.0, 3)
    assert fit is not None and np.allclose(fit[0], [[0, 1, 0]], atol=1e-5) and np.allclose(fit[1], [-2.0], atol=1e-5)
    assert _affine_fit(lambda X: torch.cos(X[..., :1]).float(), 3) is None
    with pytest.raises(ExportError, match="not affine"):
        _linear_signals(Filt(lambda X: torch.cos(X[:, :2]).float()), 4)


ARM_TINY = ["--set", "n_init_runs=4", "--set", "runs_per_cycle=1", "--set", "eval_episodes=1",
            "--set", "model.max_epochs=3", "--set", "policy.layers=1", "--set", "policy.width=8",
            "--set", "improve.n_rollouts=8", "--set", "improve.max_iterations=2", "--set", "improve.min_iterations=1",
            "--set", "improve.val_size=8", "--set", "improve.val_every=1"]


@pytest.mark.slow
def test_an_arm_exports_with_its_forward_kinematics(tmp_path: Path) -> None:
    """Baxter's barrier signal (the tool point, a URDF link position) runs as numpy FK in the export."""
    run = tmp_path / "bx"
    cmd = [sys.executable, "-m", "stlctl", "train", "baxter_pick_place", "--robot", "baxter", "--run", str(run),
           "--cycles", "1", "--seed", "0", *ARM_TINY]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    out = export_run(run, tmp_path / "ctrl")
    meta = json.loads((out / "controller.json").read_text())
    assert "chain" in meta["filter"]["signal_maps"]["groups"]
    ctrl = stlctl.Controller.load(run)
    states = _bench_states(10, "baxter")                      # 10 runs of 20 states from the starts, joints wandering
    np.save(tmp_path / "states.npy", states)
    res = subprocess.run([sys.executable, "-c", BLOCKED, str(out), str(tmp_path / "states.npy")],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout)
    for use in (True, False):
        ref, modified = _in_package(ctrl, states, use)
        np.testing.assert_allclose(np.array(got[str(use)]["u"]), ref, rtol=0, atol=1e-6)
        assert got[str(use)]["modified"] == modified
    assert got["True"]["modified"] > 0
