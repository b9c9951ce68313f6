"""Recalibration while a cycle collects (issue 13): each row's lambda is raised to the conformal quantile
of *this* cycle's model on the runs its own policy collected so far, and the evaluation uses it.

The lambdas in ``calibration.json`` are recomputed here by another route (the cycle's filter built
afresh, scored on the runs read back from the data files); a collection interrupted and resumed
must give the same runs and the same lambdas as an unbroken one.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from stlctl.loop.context import RunContext
from stlctl.loop.controller import cycle_filter
from stlctl.loop.rundata import RunData
from stlctl.safety.calibration import normalised_scores, row_lambdas
from tests.test_collection_safety import invoke

EVERY, RUNS = 2, 5
SMALL = ["--set", "n_init_runs=8", "--set", f"runs_per_cycle={RUNS}", "--set", "eval_episodes=3",
         "--set", "eval_workers=1", "--set", "model.max_epochs=5", "--set", "policy.layers=1",
         "--set", "policy.width=8", "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=5",
         "--set", "improve.min_iterations=1", "--set", "improve.val_size=8", "--set", "improve.val_every=1",
         "--set", f"cbf.recalibrate_every={EVERY}"]


def events(run: Path, name: str) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()
            if json.loads(line).get("event") == name]


def expected_lambdas(run: Path, n_runs: tuple[int, ...]) -> np.ndarray:
    """Cycle 1's lambdas after recalibrating on its first ``n`` runs for each ``n``, recomputed here."""
    ctx = RunContext.open(run)
    runs = [(r.states, r.controls) for r in RunData.read(ctx.run).of("collect", 1)]
    lam = np.full(len(ctx.spec.barriers), ctx.cfg.cbf.lam)  # cycle 1 starts from the paper's lambda
    for n in n_runs:
        filt = cycle_filter(ctx, ctx.load_model(1), 1)
        filt.reseed(0)  # recalibration scores with the masks of seed 0
        q = row_lambdas(normalised_scores(filt, runs[:n]), ctx.cfg.cbf.lam, ctx.cfg.cbf.calibrate_delta)
        lam = np.maximum(lam, q)
    return lam


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("recal") / "run"
    invoke("train", "reach_avoid", "--robot", "unicycle", "--run", str(run), "--cycles", "2", "--seed", "4", *SMALL)
    return run


def test_lambdas_are_the_conformal_quantile_of_the_cycles_own_runs(trained: Path) -> None:
    recal = [e for e in events(trained, "recalibration") if e["cycle"] == 1]
    # before runs 2 and 4: from the first 2, then the first 4 runs of cycle 1
    assert [e["runs"] for e in recal] == [2, 4]
    doc = json.loads((trained / "cycles" / "001" / "calibration.json").read_text())
    assert doc["source"] == "collect" and doc["runs"] == 4
    ctx = RunContext.open(trained)
    prior = np.full(len(ctx.spec.barriers), ctx.cfg.cbf.lam)
    np.testing.assert_allclose(doc["prior_lam_rows"], prior)
    lam = expected_lambdas(trained, (2, 4))
    np.testing.assert_allclose(doc["lam_rows"], lam, rtol=1e-12)
    assert (np.asarray(doc["lam_rows"]) >= prior).all()
    # the evaluation's filter is built with them
    np.testing.assert_allclose(cycle_filter(ctx, ctx.load_model(1), 1).lam_rows, lam, rtol=1e-12)


def test_an_interrupted_collection_resumes_to_the_same_runs_and_lambdas(trained: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    # as if killed after cycle 1's run 3 (index 2) was written: later files and steps gone
    for p in sorted((run / "data").glob("run-*.npz")):
        with np.load(p) as z:
            meta = json.loads(str(z["meta"]))
        if (meta["phase"], meta["cycle"]) == ("collect", 1) and meta["index"] >= 3 or meta["cycle"] > 1:
            p.unlink()
    shutil.rmtree(run / "cycles" / "002")
    (run / "cycles" / "001" / "eval.json").unlink()
    doc = json.loads((run / "cycles" / "001" / "calibration.json").read_text())
    doc["lam_rows"] = expected_lambdas(trained, (2,)).tolist()  # what the file held after run index 2
    (run / "cycles" / "001" / "calibration.json").write_text(json.dumps(doc))
    (run / "state.json").write_text(json.dumps({"done": ["init:0", "model:1", "policy:1"]}))
    recorded = json.loads((run / "collection.json").read_text())  # the collect step records its runs at its end
    (run / "collection.json").write_text(json.dumps({k: v for k, v in recorded.items() if k == "0"}))
    invoke("train", "--resume", str(run))
    a = RunData.read(RunContext.open(trained).run).of("collect", 1)
    b = RunData.read(RunContext.open(run).run).of("collect", 1)
    assert len(a) == len(b) == RUNS
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.states, rb.states)
        np.testing.assert_array_equal(ra.controls, rb.controls)
    lam_a = json.loads((trained / "cycles" / "001" / "calibration.json").read_text())["lam_rows"]
    lam_b = json.loads((run / "cycles" / "001" / "calibration.json").read_text())["lam_rows"]
    np.testing.assert_allclose(lam_b, lam_a, rtol=1e-6)


def test_off_leaves_cycle_one_on_the_papers_lambda(tmp_path: Path) -> None:
    run = tmp_path / "run"
    small = [a.replace(f"cbf.recalibrate_every={EVERY}", "cbf.recalibrate_every=0") for a in SMALL]
    invoke("train", "reach_avoid", "--robot", "unicycle", "--run", str(run), "--cycles", "2", "--seed", "4", *small)
    assert events(run, "recalibration") == []
    assert not (run / "cycles" / "001" / "calibration.json").exists()
