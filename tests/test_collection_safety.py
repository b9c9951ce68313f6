"""Safety of the system runs themselves (issue 13): per cycle, runs that violated a safety row, runs
ended by the emergency stop, the worst barrier value, in collection.json, report.md, `stlctl report`
and `stlctl eval --json`.

Every count is checked against a recomputation straight from the run's data files by another route:
numpy reads each ``run-*.npz``, the robot's torch signal maps and :meth:`stlctl.spec.Barrier.value`
give each row on the whole trajectory, the row's window ``[a, b]`` masks the steps.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.robots.descriptor import load_robot
from stlctl.spec import load_spec

runner = CliRunner()
SMALL = ["--set", "n_init_runs=8", "--set", "runs_per_cycle=3", "--set", "eval_episodes=3", "--set", "eval_workers=1",
         "--set", "model.max_epochs=5", "--set", "policy.layers=1", "--set", "policy.width=8",
         "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=5", "--set", "improve.min_iterations=1",
         "--set", "improve.val_size=8", "--set", "improve.val_every=1"]


def invoke(*args: str) -> str:
    r = runner.invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return r.stdout  # progress lines go to stderr


def recount(run: Path) -> dict[int, dict[str, Any]]:
    """Per cycle, from the data files alone: runs, violated, estops, min_barrier."""
    robot = load_robot(run / "robot.yaml")
    spec = load_spec(run / "spec.stl", robot)
    out: dict[int, dict[str, Any]] = {}
    for p in sorted((run / "data").glob("run-*.npz")):
        with np.load(p) as z:
            states, meta = z["states"], json.loads(str(z["meta"]))
        sig = robot.signals_of(torch.as_tensor(states, dtype=torch.float64))
        t = np.arange(len(states))
        worst = np.inf
        for bar in spec.barriers:
            vals = bar.value(sig).numpy()
            window = (t >= bar.a) & (t <= bar.b)
            if window.any():
                worst = min(worst, float(vals[window].min()))
        c = out.setdefault(int(meta["cycle"]), {"runs": 0, "violated": 0, "estops": 0, "min_barrier": np.inf})
        c["runs"] += 1
        c["violated"] += int(worst < 0)
        c["estops"] += int(meta.get("estop_step") is not None)
        c["min_barrier"] = min(c["min_barrier"], worst)
    return out


def check_against_data(run: Path, recorded: dict[str, Any]) -> None:
    want = recount(run)
    assert sorted(int(k) for k in recorded) == sorted(want)
    for k, w in want.items():
        got = recorded[str(k)]
        assert (got["runs"], got["violated"], got["estops"]) == (w["runs"], w["violated"], w["estops"])
        assert got["min_barrier"] == pytest.approx(w["min_barrier"], abs=1e-9)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two cycles on the unicycle: initial exploration (cycle 0) and one collection (cycle 1)."""
    run = tmp_path_factory.mktemp("coll") / "run"
    invoke("train", "reach_avoid", "--robot", "unicycle", "--run", str(run), "--cycles", "2", "--seed", "3", *SMALL)
    return run


def test_recorded_counts_equal_a_recount_from_the_data_files(trained: Path) -> None:
    recorded = json.loads((trained / "collection.json").read_text())
    assert set(recorded) == {"0", "1"}  # init and collect:1; the last cycle collects nothing
    assert recorded["0"]["runs"] == 8 and recorded["1"]["runs"] == 3
    check_against_data(trained, recorded)


def test_report_md_stlctl_report_and_eval_json_carry_them(trained: Path) -> None:
    recorded = json.loads((trained / "collection.json").read_text())
    report = (trained / "report.md").read_text()
    text = invoke("report", str(trained))
    for k, c in recorded.items():
        row = f"| {k} | {c['phase']} | {c['runs']} | {c['violated']} | {c['estops']} | {c['min_barrier']:+.4f} |"
        assert row in report and row in text
    assert report.index("| cycle | w/ CBF success") < report.index("| cycle | phase | runs | violated")
    doc = json.loads(invoke("eval", str(trained), "--cycle", "1", "--episodes", "1", "--json"))
    col = doc["collection"]  # cycles 0 to 1: the data of cycle 1 and cycle 1's own runs
    assert [c["cycle"] for c in col["cycles"]] == [0, 1]
    assert col["runs"] == 11
    assert col["violated"] == recorded["0"]["violated"] + recorded["1"]["violated"]
    assert col["estops"] == recorded["0"]["estops"] + recorded["1"]["estops"]
    assert col["min_barrier"] == min(recorded["0"]["min_barrier"], recorded["1"]["min_barrier"])
    rep = json.loads(invoke("report", str(trained), "--json"))
    assert rep[0]["collection"] == col


def test_a_run_without_collection_json_is_counted_from_its_data(trained: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(trained, old)
    (old / "collection.json").unlink()  # as a run written before the file existed
    doc = json.loads(invoke("report", str(old), "--json"))[0]["collection"]
    check_against_data(old, {str(c["cycle"]): c for c in doc["cycles"]})
    assert not (old / "collection.json").exists()  # reading writes nothing
    (old / "collection.json").write_text("{not json")
    r = runner.invoke(app, ["report", str(old)])
    assert r.exit_code == 1 and "collection.json is damaged" in r.output and "Traceback" not in r.output


def _explore(run: Path, *sets: str) -> dict[str, Any]:
    invoke("collect", "reach_avoid", "--robot", "unicycle", "--run", str(run), "--set", "n_init_runs=10", *sets)
    recorded = json.loads((run / "collection.json").read_text())
    check_against_data(run, recorded)
    return recorded["0"]


def test_planted_unsafe_exploration_is_counted_and_gentle_exploration_is_not(tmp_path: Path) -> None:
    # wide, strongly correlated exploration without the emergency stop: the robot drives into the
    # obstacle or out of the arena, and nothing stops it, so violations are not just e-stops
    wild = _explore(tmp_path / "wild", "--set", "explore.correlation=0.9", "--set", "emergency_stop=false")
    assert wild["violated"] > 0 and wild["estops"] == 0 and wild["min_barrier"] < -0.5
    # tiny controls around zero from safe initial states: no row is ever violated
    calm = _explore(tmp_path / "calm", "--set", "explore.amplitude=0.05", "--set", "explore.centre=zero")
    assert calm["violated"] == 0 and calm["estops"] == 0 and calm["min_barrier"] > 0
