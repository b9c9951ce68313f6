"""Training from Python: ``stlctl.train`` and ``stlctl.resume`` give the command line's run, and a
controller, on a tiny point-mass run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import stlctl

# The same tiny settings twice: typed for the API (dotted keys and a nested section mixed), as text for --set.
TINY = {"n_init_runs": 3, "runs_per_cycle": 2, "eval_episodes": 2, "eval_workers": 1, "model.hidden": [16],
        "model.max_epochs": 3, "policy": {"layers": 1, "width": 8}, "improve.n_rollouts": 4,
        "improve.max_iterations": 2, "improve.min_iterations": 1, "improve.val_size": 4, "improve.val_every": 1}
TINY_SETS = [a for k, v in (("n_init_runs", 3), ("runs_per_cycle", 2), ("eval_episodes", 2), ("eval_workers", 1),
                            ("model.hidden", "[16]"), ("model.max_epochs", 3), ("policy.layers", 1),
                            ("policy.width", 8), ("improve.n_rollouts", 4), ("improve.max_iterations", 2),
                            ("improve.min_iterations", 1), ("improve.val_size", 4), ("improve.val_every", 1))
             for a in ("--set", f"{k}={v}")]


def _evals(run: Path) -> list[dict]:
    """Both cycles' evaluations without their step timings (``*_ms_*``), which differ run to run."""
    def numbers(d: object) -> object:
        return {k: numbers(v) for k, v in d.items() if "_ms_" not in k} if isinstance(d, dict) else d
    return [numbers(json.loads((run / "cycles" / f"{k:03d}" / "eval.json").read_text())) for k in (1, 2)]


def test_train_then_resume_equals_the_command_line(tmp_path: Path) -> None:
    seen: list[int] = []
    ctrl = stlctl.train("point_mass_reach", "point_mass", tmp_path / "api", cycles=2, seed=1, settings=TINY,
                        on_eval=lambda rec: seen.append(rec.cycle))
    assert isinstance(ctrl, stlctl.Controller) and ctrl.cycle == 2 and seen == [1, 2]
    assert Path(ctrl.run_dir) == tmp_path / "api" and (tmp_path / "api" / "report.md").is_file()
    ctrl.reset()
    assert ctrl.act([-1.4, 0.1, 0.0, 0.0]).shape == (2,)

    cmd = [sys.executable, "-m", "stlctl", "train", "point_mass_reach", "--robot", "point_mass", "--run",
           str(tmp_path / "cli"), "--cycles", "2", "--seed", "1", *TINY_SETS]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stderr[-2000:]
    assert _evals(tmp_path / "api") == _evals(tmp_path / "cli")
    for name in ("policy.pt", "model.pt"):
        a = torch.load(tmp_path / "api" / "cycles" / "002" / name, weights_only=False)
        b = torch.load(tmp_path / "cli" / "cycles" / "002" / name, weights_only=False)
        sa, sb = (d.get("state_dict", d) if isinstance(d, dict) else d for d in (a, b))
        for key in sa:
            if isinstance(sa[key], torch.Tensor):
                assert torch.equal(sa[key], sb[key]), (name, key)

    assert stlctl.resume(tmp_path / "api").cycle == 2          # finished, and the lock was released: at once
    assert stlctl.resume(tmp_path / "api", cycles=3).cycle == 3  # extended by one cycle


@pytest.mark.parametrize(("settings", "message"), [
    ({"improve.lr": "abc"}, "improve.lr"),
    ({"no.such": 1}, "unknown setting"),
    ([("cycles", 1)], "expected a mapping"),
    ({"": 1}, "non-empty"),
    ({"cycles": 1, "cycles.x": 2}, "cycles is a setting, not a section"),
])
def test_bad_settings_are_user_errors_and_write_nothing(tmp_path: Path, settings: object, message: str) -> None:
    with pytest.raises(stlctl.UserError, match=message):
        stlctl.train("point_mass_reach", "point_mass", tmp_path / "run", settings=settings)  # type: ignore[arg-type]
    assert not (tmp_path / "run").exists()


def test_resume_of_a_folder_that_is_no_run(tmp_path: Path) -> None:
    with pytest.raises(stlctl.UserError, match="not a stlctl run directory"):
        stlctl.resume(tmp_path)
    with pytest.raises(stlctl.UserError, match="no run directory"):
        stlctl.resume(tmp_path / "missing")


def test_a_run_without_a_policy_says_how_to_continue(tmp_path: Path) -> None:
    """'has no trained policy yet (run stlctl train or train-policy)' left out the command that goes on
    from where the run is: 'stlctl train --resume RUN' (qa)."""
    from typer.testing import CliRunner

    from stlctl.cli import app

    run = tmp_path / "r"
    res = CliRunner().invoke(app, ["collect", "point_mass_reach", "--robot", "point_mass", "--run", str(run),
                                   "--set", "n_init_runs=2"])
    assert res.exit_code == 0, res.output
    for args in (["eval", str(run)], ["export", str(run), "--out", str(tmp_path / "x")]):
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 1 and f"stlctl train --resume {run}" in res.output, res.output
    with pytest.raises(stlctl.UserError, match="train --resume"):
        stlctl.Controller.load(run)
