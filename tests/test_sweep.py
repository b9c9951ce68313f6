"""``stlctl sweep`` on a local Ray with two workers, and ``stlctl report SWEEP_DIR``.

One Ray session serves the module (its start-up costs seconds); the sweep command finds it
initialised and uses it. The task is the unicycle reach-avoid spec with tiny settings (one cycle,
a few runs), so a trial takes seconds; half of the grid has ``improve.n_rollouts=0``, which the
settings refuse, so those trials fail at once while the others run.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.loop.sweep import SweepError, Trial, open_manifest, parse_grid, parse_seeds, plan_trials

ray = pytest.importorskip("ray")

TINY = ["--cycles", "1"] + [a for kv in ("n_init_runs=6", "runs_per_cycle=2", "eval_episodes=4", "model.hidden=[16,16]",
                                         "model.max_epochs=5", "policy.layers=1", "policy.width=8",
                                         "improve.max_iterations=5", "improve.min_iterations=1",
                                         "improve.val_size=8", "improve.val_every=2") for a in ("--set", kv)]
OK, BAD = "reach_avoid__n_rollouts-8", "reach_avoid__n_rollouts-0"


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, object_store_memory=100 * 2**20)
    yield
    ray.shutdown()


def sweep(out: Path, *extra: str):
    return CliRunner().invoke(app, ["sweep", "reach_avoid", "--robot", "unicycle", "--seeds", "0-1",
                                    "--grid", "improve.n_rollouts=8,0", "--out", str(out), *TINY, *extra])


def test_seeds_grid_and_names() -> None:
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5,0,2-3,2") == [0, 2, 3, 5]
    for bad in ("3-1", "a", "", "1-"):
        with pytest.raises(SweepError):
            parse_seeds(bad)
    grid = parse_grid(["model.hidden=[32,32],[64, 64]", "improve.lr=1e-3,0.005"])
    assert grid == {"model.hidden": [[32, 32], [64, 64]], "improve.lr": [0.001, 0.005]}
    for bad in (["improve.lr"], ["=1,2"], ["seed=1,2"], ["a=1", "a=2"]):
        with pytest.raises(SweepError):
            parse_grid(bad)
    trials = plan_trials(["/x/reach_avoid.stl", "/y/other.stl"], [0, 1], grid)
    assert len(trials) == 2 * 2 * 2 * 2 and len({t.name for t in trials}) == 16
    t = trials[0]
    assert t.name == "reach_avoid__hidden-32-32-_lr-0.001__s0" and t.point() == "model.hidden=[32, 32],improve.lr=0.001"
    assert t.overrides({"improve": {"nu": 2.0}, "seed": 9}) == {
        "improve": {"nu": 2.0, "lr": 0.001}, "model": {"hidden": [32, 32]}, "seed": 0}
    with pytest.raises(SweepError, match="share the run directory"):
        plan_trials(["/a/s.stl", "/b/s.stl"], [0], {})


def test_a_folder_of_another_sweep_is_refused(tmp_path: Path) -> None:
    from stlctl.loop.sweep import save_manifest

    trials = [Trial("s__s0", "/s.stl", 0)]
    save_manifest(tmp_path, open_manifest(tmp_path, "unicycle", {"cycles": 1}, trials))
    (tmp_path / "s__s0").mkdir()  # a trial has started (a manifest whose trials never started is replaced)
    with pytest.raises(SweepError, match="use another --out"):
        open_manifest(tmp_path, "unicycle", {"cycles": 2}, trials)


def test_without_ray_the_command_says_how_to_get_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    r = CliRunner().invoke(app, ["sweep", "reach_avoid", "--robot", "unicycle", "--out", str(tmp_path / "s")])
    assert r.exit_code == 1, r.output
    assert "pip install 'stlctl[ray]'" in r.output and "Traceback" not in r.output


def _eval(run: Path) -> dict:
    return json.loads((run / "cycles" / "001" / "eval.json").read_text())


def test_sweep_on_ray_resumes_and_reports(tmp_path: Path, local_ray: None) -> None:
    out = tmp_path / "sw"
    r = sweep(out)
    assert r.exit_code == 1, r.output  # two trials fail ...
    doc = json.loads((out / "sweep.json").read_text())
    assert sorted(doc["trials"]) == [f"{BAD}__s0", f"{BAD}__s1", f"{OK}__s0", f"{OK}__s1"]
    for s in (0, 1):
        bad = doc["trials"][f"{BAD}__s{s}"]
        assert bad["status"] == "failed" and "n_rollouts" in bad["error"], bad
        good = doc["trials"][f"{OK}__s{s}"]  # ... and the others still ran, each a whole run directory
        assert good["status"] == "done" and good["peak_rss_mb"] > 50, good
        assert (out / f"{OK}__s{s}" / "state.json").is_file() and _eval(out / f"{OK}__s{s}")["cycle"] == 1
    assert f"2 trial(s) failed: {BAD}__s0, {BAD}__s1" in r.output
    assert "warning: --grid point improve.n_rollouts=0: improve.n_rollouts: must be >= 1, got 0; its trials will " \
           "fail" in r.output  # said before any trial ran, and the others still ran
    pids = {doc["trials"][f"{OK}__s{s}"]["pid"] for s in (0, 1)}
    assert len(pids) == 2  # one worker process per trial

    # interrupt one finished trial's last step: the same command resumes it, skips the other
    run0, run1 = out / f"{OK}__s0", out / f"{OK}__s1"
    before = _eval(run0)
    state = json.loads((run0 / "state.json").read_text())
    state["done"].remove("eval:1")
    (run0 / "state.json").write_text(json.dumps(state))
    (run0 / "cycles" / "001" / "eval.json").unlink()
    untouched = (run1 / "state.json").stat().st_mtime_ns
    r2 = sweep(out)
    assert r2.exit_code == 1, r2.output
    assert f"{OK}__s0: resumed, done" in r2.output and f"{OK}__s1: already done" in r2.output
    assert (run1 / "state.json").stat().st_mtime_ns == untouched
    after = _eval(run0)
    assert {k: v for k, v in after.items() if k not in ("cbf", "no_cbf")} == \
           {k: v for k, v in before.items() if k not in ("cbf", "no_cbf")}
    for mode in ("cbf", "no_cbf"):  # the same seed and model: the same evaluation (timings aside)
        for key in ("success_rate", "unsafe_rate", "mean_robustness", "episodes", "estops"):
            assert after[mode][key] == before[mode][key], (mode, key)

    rep = CliRunner().invoke(app, ["report", str(out)])
    assert rep.exit_code == 0, rep.output
    assert "grid point improve.n_rollouts=8 (seeds 0 1)" in rep.output
    assert f"{BAD}__s0: failed" in rep.output
    rows = list(csv.DictReader((out / "sweep_report.csv").open()))
    assert len(rows) == 1 and rows[0]["grid_point"] == "improve.n_rollouts=8" and rows[0]["seeds"] == "0 1"
    evals = [_eval(run0), _eval(run1)]
    for mode in ("cbf", "no_cbf"):
        vals = [e[mode]["mean_robustness"] for e in evals]
        assert float(rows[0][f"{mode}_mean_robustness_mean"]) == pytest.approx(sum(vals) / 2, rel=1e-5)
        assert float(rows[0][f"{mode}_mean_robustness_min"]) == pytest.approx(min(vals), rel=1e-5)
        assert float(rows[0][f"{mode}_mean_robustness_max"]) == pytest.approx(max(vals), rel=1e-5)


def test_local_processes_report_failed_trials(tmp_path: Path) -> None:
    """--backend local (no Ray): trials in their own processes; a trial that cannot start (its folder
    holds someone's files) fails alone, recorded in the manifest."""
    out = tmp_path / "loc"
    (out / "reach_avoid__s3").mkdir(parents=True)
    (out / "reach_avoid__s3" / "notes.txt").write_text("mine")
    r = CliRunner().invoke(app, ["sweep", "reach_avoid", "--robot", "unicycle", "--seeds", "3", "--backend", "local",
                                 "--workers", "2", "--out", str(out)])
    assert r.exit_code == 1, r.output
    (name, t), = json.loads((out / "sweep.json").read_text())["trials"].items()
    assert name == "reach_avoid__s3" and t["status"] == "failed"
    assert "reach_avoid__s3" in t["error"] and t["pid"] != __import__("os").getpid()
    assert (out / "reach_avoid__s3" / "notes.txt").read_text() == "mine"
