"""``stlctl sweep``: an --out it cannot use (was exit 70), or settings no grid point could run with (was
one failed trial per spec, grid point and seed), is one error line before any trial runs. A grid point
that cannot run among others that can is said up front and fails as its trials (``test_sweep.py``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.parametrize("args, message", [
    (["--out", "/proc/sw"], "cannot create the sweep folder /proc/sw"),    # FileNotFoundError: exit 70
    (["--out", "f.txt"], "is a file: give a folder for the sweep"),           # NotADirectoryError: exit 70
    (["--out", "f.txt/sub"], "f.txt is a file, not a folder"),                # exit 70
    (["--out", "sw", "--grid", "improve.lr=abc"], "--grid point improve.lr=abc: improve.lr: expected float"),
    (["--out", "sw", "--grid", "improve.n_rollouts=0,-1", "--grid", "policy.width=8,16"],
     "--grid point improve.n_rollouts=0,policy.width=8: improve.n_rollouts: must be >= 1"),
    (["--out", "sw", "--grid", "no.such=1"], "--grid point no.such=1: unknown setting 'no'"),
    (["--out", "sw", "--set", "improve.lr=abc"], "improve.lr: expected float"),
])
def test_a_sweep_that_cannot_run_is_refused_before_it_starts(tmp_path: Path, args: list[str], message: str) -> None:
    (tmp_path / "f.txt").write_text("x")
    cmd = [sys.executable, "-m", "stlctl", "sweep", "point_mass_reach", "--robot", "point_mass", "--seeds", "0",
           "--backend", "local", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 1, res.stdout[-1000:] + res.stderr[-2000:]
    assert message in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "sw").exists()                                    # no manifest, no trial folder
