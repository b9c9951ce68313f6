"""``stlctl report RUN...`` on runs of different specs or robots: the spread (mean and min-max across
runs) is per task, not one mean of fire-fighting's and Baxter's success rates read as one task's seeds."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RUNS = Path(__file__).resolve().parents[1] / "docs" / "runs"


def _report(*names: str) -> str:
    res = subprocess.run([sys.executable, "-m", "stlctl", "report", *(str(RUNS / n) for n in names)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


def test_the_spread_is_per_spec_and_robot() -> None:
    text = _report("ffD_s0", "ffD_s1", "bxD_s0", "bxD_s1")
    assert "\nacross runs: mean (min-max)" not in text           # was: one table over all four runs
    ff = text.split("across runs of firefighting on firefighting: mean (min-max)\n")[1]
    assert "across runs of baxter_pick_place on baxter: mean (min-max)" in text
    assert ff.splitlines()[2].split(" | ")[1] == "2"                 # cycle 1 over the two fire-fighting runs
    text = _report("ffD_s0", "bxD_s0")
    assert "no spread across runs: each run is of another spec or robot" in text and "across runs of" not in text


def test_runs_of_one_task_keep_their_one_spread() -> None:
    assert "\nacross runs: mean (min-max)" in _report("ffD_s0", "ffD_s1")
