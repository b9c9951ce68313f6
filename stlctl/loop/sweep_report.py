"""``stlctl report SWEEP_DIR``: a sweep's evaluations per spec, grid point and cycle, across seeds.

Per (spec, grid point) the table is today's spread table (:func:`stlctl.loop.report.spread_markdown`:
mean and min-max over the seeds' runs, both modes); the same numbers go to
``SWEEP_DIR/sweep_report.csv``, one row per (spec, grid point, cycle), for plotting. Trials that
failed, or have no evaluated cycle yet, are listed by name with their status and error.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from stlctl.atomic import atomic_write_text
from stlctl.errors import UserError
from stlctl.loop.evaluate import CycleEval
from stlctl.loop.report import cycle_rows, spread_markdown
from stlctl.loop.sweep import MANIFEST, SweepError, point_text, read_manifest
from stlctl.runs import RunDir

CSV_NAME = "sweep_report.csv"
METRICS = ("success_rate", "unsafe_rate", "mean_robustness")


def is_sweep(path: Path) -> bool:
    return (Path(path) / MANIFEST).is_file()


def _groups(out: Path, doc: dict[str, Any]) -> tuple[dict[tuple[str, str], list[tuple[int, list[CycleEval]]]],
                                                     list[str]]:
    """``{(spec, point): [(seed, rows)]}`` for trials with evaluated cycles, and lines for the others."""
    groups: dict[tuple[str, str], list[tuple[int, list[CycleEval]]]] = {}
    missing = []
    for name, t in sorted(doc["trials"].items()):
        point = point_text(t.get("grid") or {})  # as the sweep command prints it (true, not Python's True)
        run_dir = out / name
        error = t.get("error")
        try:
            rows = cycle_rows(RunDir.open(run_dir)) if (run_dir / "state.json").is_file() else []
        except UserError as exc:  # one damaged run directory does not hide the others
            rows, error = [], str(exc)
        if t.get("status") == "failed" or not rows:
            why = f": {error}" if error else ""
            missing.append(f"  {name}: {t.get('status', 'pending')}{', no evaluated cycle' if not rows else ''}{why}")
        if rows:
            groups.setdefault((Path(t["spec"]).stem, point), []).append((int(t["seed"]), rows))
    return groups, missing


def _csv(groups: dict[tuple[str, str], list[tuple[int, list[CycleEval]]]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head = ["spec", "grid_point", "cycle", "seeds"]
    for mode in ("cbf", "no_cbf"):
        head += [f"{mode}_{m}_{s}" for m in METRICS for s in ("mean", "min", "max")]
    w.writerow([*head, "system_runs_min", "system_runs_max"])
    for (spec, point), runs in sorted(groups.items()):
        for c in sorted({r.cycle for _, rows in runs for r in rows}):
            at = [r for _, rows in runs for r in rows if r.cycle == c]
            row: list[Any] = [spec, point, c, " ".join(str(s) for s, rows in runs if any(r.cycle == c for r in rows))]
            for mode in ("cbf", "no_cbf"):
                for m in METRICS:
                    vals = [getattr(r.modes[mode], m) for r in at if mode in r.modes]
                    row += ([f"{sum(vals) / len(vals):.6g}", f"{min(vals):.6g}", f"{max(vals):.6g}"] if vals
                            else ["", "", ""])
            sr = [r.system_runs for r in at]
            w.writerow([*row, min(sr), max(sr)])
    return buf.getvalue()


def sweep_report(out: Path) -> tuple[str, Path]:
    """Markdown text of the sweep under ``out``, and the CSV written next to its manifest."""
    out = Path(out)
    doc = read_manifest(out)
    if doc is None:
        raise SweepError(f"{out} is not a sweep directory (no {MANIFEST})")
    groups, missing = _groups(out, doc)
    n = len(doc["trials"])
    parts = [f"sweep {out}: {n} trials on {Path(str(doc.get('robot') or '?')).stem}; "
             "per cycle mean (min-max) across seeds"]
    for (spec, point), runs in sorted(groups.items()):
        seeds = " ".join(str(s) for s, _ in runs)
        parts += [f"\n{spec}, grid point {point} (seeds {seeds})", spread_markdown([rows for _, rows in runs])]
    if missing:
        parts += [f"\nnot in the tables ({len(missing)}):", *missing]
    path = out / CSV_NAME
    atomic_write_text(path, _csv(groups))
    return "\n".join(parts), path
