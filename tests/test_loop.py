"""The learning loop on the point mass: run directories, determinism, resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.loop.config import resolve, to_dict
from stlctl.loop.context import RunContext
from stlctl.loop.controller import SafeController, cycle_filter
from stlctl.loop.episode import Exploration, emergency_stop, run_episode
from stlctl.loop.plan import Step, advance, pending, plan, run_step
from stlctl.loop.rundata import RunData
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


def make_ctx(path: Path, overrides: dict | None = None) -> RunContext:
    robot = load_robot("point_mass")
    spec = load_spec(SPEC, robot)
    cfg = resolve({**TINY, **(overrides or {})})
    run = RunDir.create(path, {"train": to_dict(cfg)}, SPEC, robot.path)
    return RunContext(run, spec, robot, cfg)


def test_plan_orders_the_steps_and_skips_the_last_collection() -> None:
    names = [s.name for s in plan(3)]
    assert names == ["init:0", "model:1", "policy:1", "collect:1", "eval:1", "model:2", "policy:2", "collect:2",
                     "eval:2", "model:3", "policy:3", "eval:3"]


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

    ep = run_episode(system, np.array([-1.0, 0.0, 0.0, 0.0]), spec.horizon, SafeController(Push()),
                     emergency_stop(spec.barriers, robot))
    assert ep.estopped and ep.estop_step < spec.horizon
    assert len(ep.states) == ep.estop_step + 1 == len(ep.controls) + 1
    last = ep.states[-1]
    assert np.hypot(last[0], last[1]) <= 0.4 + 1e-9  # it stopped on reaching the obstacle
    system.close()


@pytest.mark.slow
def test_train_small_run_writes_a_complete_run_directory(tmp_path: Path) -> None:
    ctx = make_ctx(tmp_path / "run")
    ran = advance(ctx)
    run = ctx.run
    done = run.state()["done"]
    # every planned step once; with eval_overlap, eval:1 is marked after cycle 2's model and policy
    assert sorted(done) == sorted(s.name for s in plan(2)) and done == [s.name for s in ran] and not pending(ctx)
    assert done.index("eval:1") > done.index("collect:1")
    data = RunData.read(run)
    assert len(data.runs) == 6 + 2 and len(data.of("collect", 1)) == 2
    assert not data.of("collect", 2)  # the last cycle collects nothing: no model would use it
    res = json.loads(run.cycle(1).eval_json.read_text())
    for mode in ("cbf", "no_cbf"):
        m = res[mode]
        assert m["episodes"] == 4 and 0 <= m["estops"] <= 4
        # a success is a run without a stop that satisfies task and safety: never also unsafe
        assert m["success_rate"] + m["unsafe_rate"] <= 1.0 and m["unsafe_rate"] >= m["estops"] / 4
        assert (4 * m["success_rate"]).is_integer() and (4 * m["unsafe_rate"]).is_integer()
    assert res["system_runs"] == 8 and res["transitions"] == data.n_transitions  # evaluated after collect:1
    last = json.loads(run.cycle(2).eval_json.read_text())
    assert last["system_runs"] == 8 and last["transitions"] == data.n_transitions
    assert (run.path / "plots" / "cycle001_cbf.png").exists()
    events = [m["event"] for m in run.metrics()]
    assert {"init_data", "model", "policy", "eval"} <= set(events)
    state = torch.load(run.cycle(1).policy, weights_only=True)
    assert "state_dict" in state and state["versions"]["torch"] == torch.__version__
    cfg = run.config()
    assert cfg["format_version"] == FORMAT_VERSION and "torch" in cfg["versions"]
    # cycle 2's filter: per-row lambdas from model 1's errors on the runs policy 1 collected
    cal = json.loads(run.cycle(2).calibration.read_text())
    assert not run.cycle(1).calibration.exists()
    assert len(cal["lam_rows"]) == len(ctx.spec.barriers) > 0 and min(cal["lam_rows"]) >= ctx.cfg.cbf.lam
    assert cal["transitions"] == sum(len(r.controls) for r in data.of("collect"))
    filt = cycle_filter(ctx, ctx.load_model(2), 2)
    np.testing.assert_array_equal(filt.lam_rows, cal["lam_rows"])
    assert SafeController.from_run(run.path).filter.lam_rows.tolist() == cal["lam_rows"]  # the last cycle's


def test_held_out_split_is_stable_as_data_grow(tmp_path: Path) -> None:
    ctx = make_ctx(tmp_path / "run")
    run_step(ctx, Step("init", 0))
    frac = ctx.cfg.model.val_fraction
    data = RunData.read(ctx.run)
    before = data.held_out(ctx.seeds, frac)
    assert before.dtype == torch.bool and len(before) == len(data.transitions())
    assert 0 < int(before.sum()) < len(before)  # about val_fraction of the transitions
    first = data.runs[0]
    controls = first.controls
    ctx.run.append_run(first.states, controls, phase="collect", cycle=1, index=0, estop_step=None)
    after = RunData.read(ctx.run).held_out(ctx.seeds, frac)
    assert torch.equal(after[: len(before)], before)  # no transition changed sides
    assert len(after) == len(before) + len(controls)


@pytest.mark.slow
def test_same_seed_same_numbers_and_resume_matches(tmp_path: Path) -> None:
    a = make_ctx(tmp_path / "a")
    advance(a)
    b = make_ctx(tmp_path / "b")
    # interrupt b after the policy step, then continue with fresh objects (as --resume does)
    assert [s.kind for s in advance(b, count=3)] == ["init", "model", "policy"]
    resumed = RunContext.open(b.run.path)
    assert resumed.cfg == b.cfg and pending(resumed)[0] == Step("collect", 1)
    advance(resumed)
    ea = json.loads(a.run.cycle(2).eval_json.read_text())
    eb = json.loads(b.run.cycle(2).eval_json.read_text())
    for mode in ("cbf", "no_cbf"):
        for key in ("success_rate", "unsafe_rate", "mean_robustness"):
            assert ea[mode][key] == eb[mode][key]
    pa = torch.load(a.run.cycle(2).policy, weights_only=True)["state_dict"]
    pb = torch.load(b.run.cycle(2).policy, weights_only=True)["state_dict"]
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
    ctx = make_ctx(tmp_path / "old")
    cfg = (ctx.run.path / "config.yaml").read_text().replace(f"format_version: {FORMAT_VERSION}", "format_version: 0")
    (ctx.run.path / "config.yaml").write_text(cfg)
    with pytest.raises(RunDirError, match="format 0"):
        RunDir.open(ctx.run.path)
    with pytest.raises(RunDirError, match="already exists"):
        make_ctx(tmp_path / "old")
    # naming a cycle's files, and asking for them, creates nothing
    c = ctx.run.cycle(3)
    assert not c.trained and c.read_eval() is None and ctx.run.cycles() == [] and not c.path.exists()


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


def test_corrupt_data_is_named_and_writes_no_model(tmp_path: Path) -> None:
    ctx = make_ctx(tmp_path / "nan")
    advance(ctx, ("init",), 1)
    first = RunData.read(ctx.run).runs[0]
    states = first.states.copy()
    states[1, 0] = np.inf  # a corrupt sample: training must stop cleanly, not write a NaN model
    bad = ctx.run.append_run(states, first.controls, phase="init", cycle=0, index=99)
    with pytest.raises(RunDirError, match=f"{bad.name} holds NaN or inf"):
        advance(ctx, ("model",), 1)
    assert not ctx.run.cycle(1).model.exists() and not ctx.run.is_done("model:1")


def test_model_divergence_is_a_user_error_and_keeps_the_last_checkpoint(tmp_path: Path) -> None:
    from stlctl.loop.steps import TrainingDivergedError

    ctx = make_ctx(tmp_path / "diverge", {"model": {"lr": 1e12, "max_epochs": 20}})
    advance(ctx, ("init",), 1)
    with pytest.raises(TrainingDivergedError, match="(?s)diverged.*fix the settings"):
        advance(ctx, ("model",), 1)
    assert not ctx.run.cycle(1).model.exists() and pending(ctx)[0] == Step("model", 1)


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
    doc = json.loads(r.stdout)  # progress lines go to stderr
    assert doc["system_runs"] == 6 and doc["cycle"] == 1
    assert (run / "cycles" / "001" / "eval.json").exists()  # the run's next step: recorded as eval:1
    r = runner.invoke(app, ["eval", str(run), "--episodes", "3", "--json", "--workers", "1"])
    assert r.exit_code == 0 and json.loads(r.stdout) == doc, r.output  # the worker count changes nothing
    # the same commands carry the run through cycle 2 (which collects nothing: it is the last)
    assert runner.invoke(app, ["train-model", str(run)]).exit_code == 0
    r = runner.invoke(app, ["collect", str(SPEC), "--run", str(run)])
    assert r.exit_code == 1 and "next step" in r.output and "policy" in r.output
    assert runner.invoke(app, ["train-policy", str(run)]).exit_code == 0
    r = runner.invoke(app, ["eval", str(run)])
    assert r.exit_code == 0 and "recorded as step eval:2" in r.output, r.output
    state = json.loads((run / "state.json").read_text())["done"]
    assert state == ["init:0", "model:1", "policy:1", "collect:1", "eval:1", "model:2", "policy:2", "eval:2"]
    assert runner.invoke(app, ["train-model", str(run)]).output.strip().endswith("done: nothing left")
