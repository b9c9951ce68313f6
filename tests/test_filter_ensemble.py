"""The filter's ensemble in the first cycle (``cbf.ensemble``, ``cbf.ensemble_cycles``; issue 13).

Checked here: the ensemble snapshot is the members' mean prediction and their mean dropout
covariance; a run fits the members in cycle 1 only, its cycle-1 filter predicts with their mean and
its cycle-2 filter with the single model; ``stlctl train`` and the single-step commands give the same
members and numbers bit for bit; a damaged or incomplete ensemble is one line naming the file.
``cbf.ensemble = 1`` is the earlier behaviour: ``tests/test_regression_fixture.py`` pins it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import stlctl
from stlctl.cli import app
from stlctl.learn.dynamics import DynamicsModel
from stlctl.learn.fastmodel import EnsembleNumpyModel, NumpyModel
from stlctl.loop.context import RunContext
from stlctl.loop.controller import cycle_filter

SPEC = Path(stlctl.__file__).resolve().parent / "resources" / "specs" / "reach_avoid.stl"
SETTINGS = {"n_init_runs": 8, "runs_per_cycle": 2, "eval_episodes": 4, "eval_workers": 1,
            "model.hidden": "[32, 32]", "model.max_epochs": 20, "policy.layers": 1, "policy.width": 16,
            "improve.n_rollouts": 8, "improve.max_iterations": 8, "improve.min_iterations": 2,
            "improve.val_size": 8, "improve.val_every": 4, "cbf.ensemble": 3}
SETS = [a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]


def _models(k: int) -> list[DynamicsModel]:
    torch.manual_seed(0)
    out = []
    for _ in range(k):
        m = DynamicsModel(3, 2, (16, 16), 0.1).eval()
        for p in m.parameters():  # away from the near-zero initial output layer
            p.data.normal_(0.0, 0.3)
        out.append(m)
    return out


def test_snapshot_is_the_members_mean_prediction_and_mean_covariance() -> None:
    models = _models(3)
    snap = EnsembleNumpyModel(models, n_z=10, seed=4)
    x, u = np.array([0.3, -0.2, 0.5]), np.array([0.7, -0.1])
    F, G = snap.dynamics(x)
    with torch.inference_mode():
        fg = [m.fg(torch.as_tensor(x, dtype=torch.float32)) for m in models]
    np.testing.assert_allclose(F, np.mean([f.numpy() for f, _ in fg], 0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(G, np.mean([g.numpy() for _, g in fg], 0), rtol=1e-5, atol=1e-6)
    # each member's masks come from its own child of the seed: rebuild them one by one
    singles = [NumpyModel(m, n_z=10) for m in models]
    for i, s in enumerate(singles):
        s.reseed(int(np.random.SeedSequence([4, i]).generate_state(1)[0]))
    want = np.mean([s.covariance(x, u) for s in singles], 0)
    np.testing.assert_array_equal(snap.covariance(x, u), want)
    assert np.abs(want).max() > 0  # dropout is on: the covariance is not trivially zero
    snap.reseed(4)
    np.testing.assert_array_equal(snap.covariance(x, u), want)  # reseeding restarts every member


def _run_files(run: Path) -> dict[str, str]:
    files = {}
    for p in sorted(run.rglob("*")):
        if p.is_file() and p.suffix in (".pt", ".npz") or p.name in ("eval.json", "ensemble.json", "calibration.json"):
            files[str(p.relative_to(run))] = p.read_bytes().hex() if p.suffix != ".pt" else _tensors(p)
    return files


def _tensors(path: Path) -> str:
    state = torch.load(path, weights_only=True)["state_dict"]
    return "|".join(f"{k}:{state[k].numpy().tobytes().hex()}" for k in sorted(state))


def _eval_numbers(run: Path) -> list[dict]:
    def strip(d):
        return {k: (strip(v) if isinstance(v, dict) else v) for k, v in d.items() if "ms" not in k}
    return [strip(json.loads((run / f"cycles/{k:03d}/eval.json").read_text())) for k in (1, 2)]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("ens") / "run"
    r = CliRunner().invoke(app, ["train", str(SPEC), "--robot", "unicycle", "--run", str(run), "--seed", "3",
                                 "--cycles", "2", *SETS])
    assert r.exit_code == 0, r.output
    return run


def test_members_in_cycle_one_only_and_its_filter_predicts_with_their_mean(trained: Path) -> None:
    c1, c2 = trained / "cycles/001", trained / "cycles/002"
    doc = json.loads((c1 / "ensemble.json").read_text())
    assert doc["members"] == ["ensemble-0.pt", "ensemble-1.pt", "ensemble-2.pt"]
    assert all((c1 / n).exists() for n in doc["members"])
    assert not (c2 / "ensemble.json").exists() and not list(c2.glob("ensemble-*.pt"))
    model_lines = {d["cycle"]: d for d in map(json.loads, (trained / "metrics.jsonl").read_text().splitlines())
                   if d["event"] == "model"}
    assert model_lines[1]["ensemble_members"] == 3 and model_lines[1]["ensemble_seconds"] > 0  # its own cost
    assert "ensemble_seconds" not in model_lines[2]
    from stlctl.loop.report import phases

    want = "model 90 s (76 s of it the filter ensemble), eval 10 s"
    assert phases({"model": 90.0, "eval": 10.0}, 0.0, ".0f", 76.2) == want
    share = f"({model_lines[1]['ensemble_seconds']:.1f} s of it the filter ensemble)"
    wall = next(line for line in (trained / "report.md").read_text().splitlines() if line.startswith("Wall time"))
    assert (share in wall) == (round(model_lines[1]["ensemble_seconds"], 1) > 0), wall
    ctx = RunContext.open(trained)
    members = [ctx.run.cycle(1).path / n for n in doc["members"]]
    weights = {_tensors(p) for p in members} | {_tensors(c1 / "model.pt")}
    assert len(weights) == 4  # three different fits, none of them the paper's model
    x = np.array([0.5, 0.4, 0.1, 0.2])[: ctx.robot.n_state]
    F1, G1 = cycle_filter(ctx, ctx.load_model(1), 1).dynamics(x)
    from stlctl.learn import checkpoint

    fgs = [checkpoint.load_model(p).eval().fg(torch.as_tensor(x, dtype=torch.float32)) for p in members]
    np.testing.assert_allclose(F1, np.mean([f.detach().numpy() for f, _ in fgs], 0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(G1, np.mean([g.detach().numpy() for _, g in fgs], 0), rtol=1e-5, atol=1e-6)
    model2 = ctx.load_model(2)
    F2, _ = cycle_filter(ctx, model2, 2).dynamics(x)
    np.testing.assert_allclose(F2, model2.fg(torch.as_tensor(x, dtype=torch.float32))[0].detach().numpy(),
                               rtol=1e-5, atol=1e-6)
    # cycle 2's calibration scores model 1 alone (model_cycle = 1), as before the ensemble existed
    F_cal, _ = cycle_filter(ctx, ctx.load_model(1), 2, model_cycle=1).dynamics(x)
    np.testing.assert_allclose(F_cal, ctx.load_model(1).fg(torch.as_tensor(x, dtype=torch.float32))[0].detach()
                               .numpy(), rtol=1e-5, atol=1e-6)


def test_single_step_commands_give_the_same_members_and_numbers(trained: Path, tmp_path: Path) -> None:
    run = str(tmp_path / "run")
    steps = [["collect", str(SPEC), "--robot", "unicycle", "--run", run, "--seed", "3", "--set", "cycles=2", *SETS],
             ["train-model", run], ["train-policy", run], ["collect", str(SPEC), "--run", run], ["eval", run],
             ["train-model", run], ["train-policy", run], ["eval", run]]
    for args in steps:
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, (args, r.output)
    got, want = _run_files(tmp_path / "run"), _run_files(trained)
    assert set(got) == set(want)
    assert {k for k in got if got[k] != want[k] and not k.endswith("eval.json")} == set()
    assert _eval_numbers(tmp_path / "run") == _eval_numbers(trained)


@pytest.mark.parametrize("damage", ["manifest", "member"])
def test_a_damaged_ensemble_is_one_line(trained: Path, tmp_path: Path, damage: str) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    if damage == "manifest":
        (run / "cycles/001/ensemble.json").write_text('{"members": ')
        name = "ensemble.json"
    else:
        (run / "cycles/001/ensemble-1.pt").unlink()
        name = "ensemble-1.pt"
    r = CliRunner().invoke(app, ["eval", str(run), "--cycle", "1", "--episodes", "1"])
    assert r.exit_code == 1, r.output
    assert name in r.output and "Traceback" not in r.output
    errors = [line for line in r.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and name in errors[0], r.output
