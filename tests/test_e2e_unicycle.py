"""End to end on the real components: one Create 2 in PyBullet, the learned dropout model, the LSTM
policy through Alg. 2, the Clarabel CBF filter, and the commands a user types.

A smaller version of issue 4's CI task (specs/reach_avoid.stl on robots/unicycle.yaml): fewer
runs, rollouts and iterations, and a smaller network, so it fits the suite's time budget.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--set", "n_init_runs=40", "--set", "runs_per_cycle=5", "--set", "eval_episodes=20",
         "--set", "model.hidden=[64, 64]", "--set", "policy.layers=2", "--set", "policy.width=32",
         "--set", "improve.n_rollouts=64", "--set", "improve.max_iterations=400",
         "--set", "improve.val_size=64", "--set", "improve.patience=100"]


@pytest.mark.slow
def test_train_then_eval_reach_avoid_on_the_unicycle(tmp_path: Path) -> None:
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(ROOT / "specs" / "reach_avoid.stl"), "--robot", "unicycle",
                                 "--run", str(run), "--cycles", "1", "--seed", "3", *SMALL])
    assert r.exit_code == 0, r.output
    assert "cycle 1" in r.output and (run / "report.md").exists()
    res = json.loads((run / "cycles" / "001" / "eval.json").read_text())
    assert res["cbf"]["success_rate"] >= 0.8, res
    assert res["cbf"]["unsafe_rate"] == 0.0, res
    assert res["system_runs"] == 40  # 40 random runs; the last cycle collects nothing

    # evaluating the finished run again, from its directory alone, gives the recorded numbers
    r = CliRunner().invoke(app, ["eval", str(run), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)  # progress lines go to stderr
    assert set(doc) >= {"cbf", "no_cbf", "system_runs", "transitions"}
    for mode in ("cbf", "no_cbf"):
        assert set(doc[mode]) == {"success_rate", "unsafe_rate", "mean_robustness"}
        assert doc[mode] == {k: res[mode][k] for k in doc[mode]}
    assert doc["system_runs"] == res["system_runs"] and doc["transitions"] == res["transitions"]

    shutil.copytree(run, tmp_path / "copy")  # two runs: the spread table appears
    r = CliRunner().invoke(app, ["report", str(run), str(tmp_path / "copy")])
    assert r.exit_code == 0, r.output
    assert "| cycle | w/ CBF success |" in r.output and "wall time:" in r.output
    assert "across runs: mean (min-max)" in r.output
    pct = f"{100 * res['cbf']['success_rate']:.0f}%"
    assert f"| 1 | {pct} |" in r.output
