"""The controller API on a real two-cycle run (second QA pass): files a cycle's controller needs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stlctl

TINY = ["--set", "n_init_runs=3", "--set", "runs_per_cycle=2", "--set", "eval_episodes=2", "--set", "eval_workers=1",
        "--set", "model.hidden=[16]", "--set", "model.max_epochs=3", "--set", "policy.layers=1",
        "--set", "policy.width=8", "--set", "improve.n_rollouts=4", "--set", "improve.max_iterations=2",
        "--set", "improve.min_iterations=1", "--set", "improve.val_size=4", "--set", "improve.val_every=1"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("api_runs") / "run"
    cmd = [sys.executable, "-m", "stlctl", "train", "point_mass_reach", "--robot", "point_mass", "--run", str(run),
           "--cycles", "2", "--seed", "1", *TINY]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert (run / "cycles" / "002" / "calibration.json").is_file()
    return run


def test_a_missing_calibration_is_named_not_a_silently_different_filter(run_dir: Path, tmp_path: Path) -> None:
    # Cycle 2's filter takes its per-row margins from cycles/002/calibration.json. Without the file,
    # Controller.load, eval and export built a filter with the uncalibrated margins: not the run's.
    ref = stlctl.Controller.load(run_dir)
    assert ref.cycle == 2 and ref.filter is not None
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    (copy / "cycles" / "002" / "calibration.json").unlink()
    with pytest.raises(stlctl.UserError, match=r"cycles/002/calibration.json is missing; restore it"):
        stlctl.Controller.load(copy)
    res = subprocess.run([sys.executable, "-m", "stlctl", "export", str(copy), "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "calibration.json is missing" in res.stderr and "Traceback" not in res.stderr
    assert stlctl.Controller.load(copy, cycle=1).cycle == 1   # cycle 1 has no calibration: still loads
    x = np.array([-1.4, 0.1, 0.0, 0.0])
    ref.reset()
    assert np.isfinite(ref.act(x)).all()


def test_act_refuses_a_filter_argument_that_is_not_true_or_false(run_dir: Path, tmp_path: Path) -> None:
    ctrl = stlctl.Controller.load(run_dir)
    ctrl.reset()
    x = np.array([-1.4, 0.1, 0.0, 0.0])
    for bad in (None, "no", 0):
        with pytest.raises(stlctl.UserError, match="filter must be True or False"):
            ctrl.act(x, filter=bad)
    assert ctrl.t == 0                                    # nothing ran, the step counter did not move
    ctrl.act(x, filter=np.bool_(False))
    assert ctrl.last_info["filtered"] is False
    out = stlctl.export.export_run(run_dir, tmp_path / "exp")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from stlctl_controller import Controller\n"
            "c = Controller.load(sys.argv[1]); c.reset()\n"
            "try:\n    c.act([-1.4, 0.1, 0.0, 0.0], filter=None)\nexcept TypeError as e:\n    print(e)\n")
    res = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=120)
    assert "filter must be True or False" in res.stdout, res.stdout + res.stderr


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc (a folder in which nothing can be created)")
def test_an_out_folder_that_cannot_be_created_is_one_line(run_dir: Path) -> None:
    # FileNotFoundError from mkdir (/proc/x) was a traceback, exit 70, in export and eval --out
    for cmd in (["export", str(run_dir), "--out", "/proc/stlctl_x"],
                ["eval", str(run_dir), "--episodes", "1", "--out", "/proc/stlctl_x"]):
        res = subprocess.run([sys.executable, "-m", "stlctl", *cmd], capture_output=True, text=True, timeout=120)
        assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr[-2000:]
        assert "/proc/stlctl_x" in res.stderr and "cannot create" in res.stderr
