"""The filter ensemble's bootstrap draw (whole runs, with replacement) of a few short runs can be too small
for the model's held-out split although all the runs were not: fire-fighting with 12 robots, three
initial runs (37 transitions) and seed 0 drew 6 for member 2, and the whole run stopped with "6 transitions
are too few to hold out 8" after the paper's model had fitted the 37. The member draws again."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

TINY = ["n_init_runs=3", "runs_per_cycle=2", "eval_episodes=1", "eval_workers=1", "model.hidden=[16]",
        "model.max_epochs=3", "policy.layers=1", "policy.width=8", "improve.n_rollouts=4", "improve.max_iterations=2",
        "improve.min_iterations=1", "improve.val_size=4", "improve.val_every=1"]


def test_a_member_whose_draw_is_too_small_draws_again(tmp_path: Path) -> None:
    run = tmp_path / "ff12"
    cmd = [sys.executable, "-m", "stlctl", "train", "firefighting12", "--robot", "firefighting12", "--run", str(run),
           "--cycles", "1", "--seed", "0", *(a for kv in TINY for a in ("--set", kv))]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=400, env={**os.environ,
                                                                               "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stderr[-2000:]
    members = json.loads((run / "cycles" / "001" / "ensemble.json").read_text())["members"]
    assert len(members) == 5 and all((run / "cycles" / "001" / m).is_file() for m in members)
