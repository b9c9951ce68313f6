"""The learning loop on the point mass: run directories, determinism, resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.loop.collect import Exploration, run_episode
from stlctl.loop.config import resolve, to_dict
from stlctl.loop.cycles import Trainer
from stlctl.robots.descriptor import load_robot
from stlctl.runs import FORMAT_VERSION, RunDir, RunDirError
from stlctl.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "point_mass_reach.stl"
TINY = {"n_init_runs": 6, "runs_per_cycle": 2, "eval_episodes": 4, "cycles": 2,
        "model": {"hidden": [32, 32], "max_epochs": 5, "batch_size": 64},
        "policy": {"layers": 1, "width": 16},
        "improve": {"n_rollouts": 16, "max_iterations": 8, "min_iterations": 2, "val_size": 16, "val_every": 4}}
runner = CliRunner()


def make_trainer(path: Path, overrides: dict | None = None) -> Trainer:
    robot = load_robot("point_mass")
    spec = load_spec(SPEC, robot)
    cfg = resolve({**TINY, **(overrides or {})})
    run = RunDir.create(path, {"train": to_dict(cfg)}, SPEC, robot.path)
    return Trainer(run, spec, robot, cfg, log=lambda s: None)


def test_exploration_statistics() -> None:
    robot = load_robot("point_mass")
    ex = Exploration(robot, np.random.default_rng(0), amplitude=0.5, correlation=0.9)
    ex.reset()
    u = np.array([ex(None, t) for t in range(4000)])
    assert np.all(u >= -0.5 - 1e-12) and np.all(u <= 0.5 + 1e-12)  # amplitude 0.5 of half range 1
    lag1 = np.corrcoef(u[:-1, 0], u[1:, 0])[0, 1]
    assert 0.85 < lag1 < 0.95
    white = Exploration(robot, np.random.default_rng(0))
    white.reset()
    w = np.array([white(None, t) for t in range(4000)])
    assert abs(np.corrcoef(w[:-1, 0], w[1:, 0])[0, 1]) < 0.05
    assert w.min() < -0.95 and w.max() > 0.95  # the paper's U(box)


def test_emergency_stop_ends_a_run_at_the_barrier() -> None:
    robot = load_robot("point_mass")
    spec = load_spec(SPEC, robot)
    system = robot.make_system()

    class Push:  # full thrust at the obstacle
        def reset(self) -> None: ...

        def __call__(self, x: np.ndarray, t: int) -> np.ndarray:
            return np.array([1.0, 0.0])

    ep = run_episode(system, robot, np.array([-1.0, 0.0, 0.0, 0.0]), spec.horizon, Push(), spec.barriers)
    assert ep.estopped and ep.estop_step < spec.horizon
    assert len(ep.states) == ep.estop_step + 1 == len(ep.controls) + 1
    last = ep.states[-1]
    assert np.hypot(last[0], last[1]) <= 0.4 + 1e-9  # it stopped on reaching the obstacle
    system.close()


@pytest.mark.slow
def test_train_small_run_writes_a_complete_run_directory(tmp_path: Path) -> None:
    tr = make_trainer(tmp_path / "run")
    tr.train()
    run = tr.run
    assert run.state()["done"] == [f"{s}:{k}" for s, k in tr.plan()]
    assert len(run.data_files()) == 6 + 2  # the last cycle collects nothing: no model would use it
    res = json.loads((run.cycle_dir(1) / "eval.json").read_text())
    for mode in ("cbf", "no_cbf"):
        assert 0.0 <= res[mode]["success_rate"] <= 1.0 and 0.0 <= res[mode]["unsafe_rate"] <= 1.0
    assert res["system_runs"] == 8 and res["transitions"] > 0
    last = json.loads((run.cycle_dir(2) / "eval.json").read_text())
    assert last["system_runs"] == 8 and not (run.cycle_dir(2) / "collect").exists()
    assert (run.path / "plots" / "cycle001_cbf.png").exists()
    events = [m["event"] for m in run.metrics()]
    assert {"init_data", "model", "policy", "eval"} <= set(events)
    state = torch.load(run.cycle_dir(1) / "policy.pt", weights_only=True)
    assert "state_dict" in state and state["versions"]["torch"] == torch.__version__
    cfg = run.config()
    assert cfg["format_version"] == FORMAT_VERSION and "torch" in cfg["versions"]
    # cycle 2's filter: per-row lambdas from model 1's errors on the runs policy 1 collected
    cal = json.loads((run.cycle_dir(2) / "calibration.json").read_text())
    assert not (run.cycle_dir(1) / "calibration.json").exists()
    assert len(cal["lam_rows"]) == len(tr.spec.barriers) > 0 and min(cal["lam_rows"]) >= tr.cfg.cbf.lam
    assert cal["transitions"] == sum(len(u) for _, u, m in run.iter_runs() if m["phase"] == "collect")
    filt = tr.make_filter(tr.load_model(2), 2, "eval")
    np.testing.assert_array_equal(filt.lam_rows, cal["lam_rows"])


def test_held_out_split_is_stable_as_data_grow(tmp_path: Path) -> None:
    tr = make_trainer(tmp_path / "run")
    tr.step_init()
    before = tr.val_mask()
    assert before.dtype == torch.bool and len(before) == len(tr.transitions())
    assert 0 < int(before.sum()) < len(before)  # about val_fraction of the transitions
    states, controls, _ = next(iter(tr.run.iter_runs()))
    tr.run.append_run(states, controls, phase="collect", cycle=1, index=0, estop_step=None)
    after = tr.val_mask()
    assert torch.equal(after[: len(before)], before)  # no transition changed sides
    assert len(after) == len(before) + len(controls)


@pytest.mark.slow
def test_same_seed_same_numbers_and_resume_matches(tmp_path: Path) -> None:
    a = make_trainer(tmp_path / "a")
    a.train()
    b = make_trainer(tmp_path / "b")
    # interrupt b after the policy step, then continue with fresh objects (as --resume does)
    for step, k in b.plan():
        if step == "collect":
            break
        getattr(b, f"step_{step}")(*([] if step == "init" else [k]))
        b.run.mark_done(f"{step}:{k}")
    robot = load_robot(b.run.path / "robot.yaml")
    resumed = Trainer(RunDir.open(b.run.path), load_spec(b.run.path / "spec.stl", robot), robot, b.cfg)
    resumed.train()
    ea = json.loads((a.run.cycle_dir(2) / "eval.json").read_text())
    eb = json.loads((b.run.cycle_dir(2) / "eval.json").read_text())
    for mode in ("cbf", "no_cbf"):
        for key in ("success_rate", "unsafe_rate", "mean_robustness"):
            assert ea[mode][key] == eb[mode][key]
    pa = torch.load(a.run.cycle_dir(2) / "policy.pt", weights_only=True)["state_dict"]
    pb = torch.load(b.run.cycle_dir(2) / "policy.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    for (sa, _, _), (sb, _, _) in zip(a.run.iter_runs(), b.run.iter_runs(), strict=True):
        np.testing.assert_array_equal(sa, sb)


def test_run_directory_errors(tmp_path: Path) -> None:
    with pytest.raises(RunDirError, match="no run directory"):
        RunDir.open(tmp_path / "missing")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "config.yaml").write_text("format_version: 1\n")
    with pytest.raises(RunDirError, match="incomplete"):
        RunDir.open(tmp_path / "half")
    tr = make_trainer(tmp_path / "old")
    cfg = (tr.run.path / "config.yaml").read_text().replace(f"format_version: {FORMAT_VERSION}", "format_version: 0")
    (tr.run.path / "config.yaml").write_text(cfg)
    with pytest.raises(RunDirError, match="format 0"):
        RunDir.open(tr.run.path)
    with pytest.raises(RunDirError, match="already exists"):
        make_trainer(tmp_path / "old")


def test_cli_errors_for_runs(tmp_path: Path) -> None:
    r = runner.invoke(app, ["eval", str(tmp_path / "nope")])
    assert r.exit_code == 1 and "no run directory" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["train", str(SPEC), "--robot", "point_mass", "--run", str(tmp_path / "x"),
                            "--set", "model.nonsense=3"])
    assert r.exit_code == 1 and "unknown setting 'nonsense'" in r.output
    blocker = tmp_path / "blocker"  # a file where a folder must go: unwritable even for root
    blocker.write_text("")
    r = runner.invoke(app, ["train", str(SPEC), "--robot", "point_mass", "--run", str(blocker / "run")])
    assert r.exit_code == 1 and "cannot write" in r.output and "Traceback" not in r.output


def test_model_nan_stops_with_message(tmp_path: Path) -> None:
    tr = make_trainer(tmp_path / "nan")
    tr.step_init()
    tr.run.mark_done("init:0")
    p = tr.run.data_files()[0]
    with np.load(p) as z:
        states, controls = z["states"].copy(), z["controls"]
    states[1, 0] = np.inf  # a corrupt sample: training must stop cleanly, not write a NaN model
    tr.run.append_run(states, controls, phase="init", cycle=0, index=99)
    from stlctl.learn.model import ModelDivergedError

    with pytest.raises((ModelDivergedError, ValueError)):
        tr.step_model(1)
    assert not (tr.run.cycle_dir(1) / "model.pt").exists()


def test_step_commands_one_at_a_time(tmp_path: Path) -> None:
    run = tmp_path / "steps"
    sets = ["--set", "n_init_runs=4", "--set", "eval_episodes=3", "--set", "cycles=2", "--set", "runs_per_cycle=2",
            "--set", "model.max_epochs=3", "--set", "policy.layers=1", "--set", "policy.width=8",
            "--set", "improve.n_rollouts=8", "--set", "improve.max_iterations=3", "--set", "improve.min_iterations=1",
            "--set", "improve.val_size=8", "--set", "improve.val_every=1"]
    r = runner.invoke(app, ["collect", str(SPEC), "--robot", "point_mass", "--run", str(run), *sets])
    assert r.exit_code == 0, r.output
    assert "4 system runs" in r.output
    r = runner.invoke(app, ["train-policy", str(run)])  # out of order: the model comes first
    assert r.exit_code == 1 and "next step" in r.output and "model" in r.output
    assert runner.invoke(app, ["train-model", str(run)]).exit_code == 0
    assert (run / "cycles" / "001" / "model.pt").exists()
    assert runner.invoke(app, ["train-policy", str(run)]).exit_code == 0
    r = runner.invoke(app, ["collect", str(SPEC), "--run", str(run)])  # the policy's runs through the filter
    assert r.exit_code == 0 and "6 system runs" in r.output, r.output
    r = runner.invoke(app, ["eval", str(run), "--episodes", "3", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["system_runs"] == 6 and doc["cycle"] == 1
    r = runner.invoke(app, ["eval", str(run), "--episodes", "3", "--json", "--workers", "1"])
    assert r.exit_code == 0 and json.loads(r.output) == doc, r.output  # the worker count changes nothing
