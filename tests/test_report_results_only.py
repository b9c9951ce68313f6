"""``stlctl report`` on results-only copies of runs (``docs/runs/*``: config.yaml, metrics.jsonl, report.md
and the cycles' eval.json; no spec, descriptor, state or data), as docs/results.md uses them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _report(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlctl", "report", *args], capture_output=True, text=True,
                          timeout=120)


def test_report_reads_a_results_only_copy(tmp_path: Path) -> None:
    # was: "is incomplete: spec.stl is missing (not a stlctl run directory?)" for every docs/runs/* folder
    run = tmp_path / "ffD_s0"
    shutil.copytree(REPO / "docs" / "runs" / "ffD_s0", run)
    res = _report(str(run))
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [line for line in (run / "report.md").read_text().splitlines() if line.startswith("| 1 |")]
    assert rows and rows[0] in res.stdout                        # the same cycle-1 row as the run's report.md
    res = _report(str(run), "--json")
    assert res.returncode == 0, res.stderr[-2000:]
    (doc,) = json.loads(res.stdout)
    assert [c["cycle"] for c in doc["cycles"]] == sorted(int(p.name) for p in (run / "cycles").iterdir())


def test_a_folder_that_is_no_run_is_still_refused(tmp_path: Path) -> None:
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "config.yaml").write_text("format_version: 1\n")   # no cycles/: not a results copy
    res = _report(str(tmp_path / "x"))
    assert res.returncode == 1 and "is incomplete" in res.stderr and "Traceback" not in res.stderr
