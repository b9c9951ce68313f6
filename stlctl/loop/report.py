"""``report.md``: the per-cycle table in the paper's form (Table I), from the cycles' eval.json, and the
safety of the system runs collected per cycle (:mod:`stlctl.loop.collection`)."""

from __future__ import annotations

from pathlib import Path

from stlctl.atomic import atomic_write_text
from stlctl.loop.collection import collection_markdown, collection_rows
from stlctl.loop.evaluate import CycleEval, ModeStats
from stlctl.runs import RunDir

HEADER = ("| cycle | w/ CBF success | w/ CBF unsafe | w/ CBF mean rho | w/o CBF success | w/o CBF unsafe "
          "| w/o CBF mean rho | predicted success | system runs | transitions |")


def open_results(path: Path) -> RunDir:
    """A run directory to report on: a whole run, or a results-only copy (``docs/runs/*``: config.yaml,
    metrics.jsonl, report.md and the cycles' eval.json, without spec, descriptor, state and data)."""
    path = Path(path)
    results_only = (path.is_dir() and (path / "config.yaml").is_file() and (path / "cycles").is_dir()
                    and not (path / "spec.stl").exists() and not (path / "state.json").exists())
    if not results_only:
        return RunDir.open(path)
    return RunDir(path).of_this_format()


def cycle_rows(run: RunDir) -> list[CycleEval]:
    """The recorded evaluation of every evaluated cycle, in order."""
    return [CycleEval.from_dict(d) for d in (c.read_eval() for c in run.cycles()) if d is not None]


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def _mode_cells(m: ModeStats | None) -> str:
    if m is None:
        return "- | - | +nan"
    return f"{_pct(m.success_rate)} | {_pct(m.unsafe_rate)} | {m.mean_robustness:+.4f}"


def table_markdown(rows: list[CycleEval]) -> str:
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r.cycle} | {_mode_cells(r.modes.get('cbf'))} | {_mode_cells(r.modes.get('no_cbf'))} | "
                     f"{_pct(r.predicted_success)} | {r.system_runs} | {r.transitions} |")
    return "\n".join(lines)


BESIDE = "eval beside training"  # the timings key of background evaluation's overlapped seconds
ENSEMBLE = "filter ensemble"  # the timings key of the filter ensemble's fits (part of the model step)


def phases(secs: dict[str, float], beside: float, fmt: str, ensemble: float = 0.0) -> str:
    """``init 7 s, model 90 s (76 s of it the filter ensemble), ..., eval 79 s (68 s of it beside
    training)``: seconds per phase, the filter ensemble's share of the model step, and the part of
    evaluation that ran in the background while the next cycle trained (each shown when it rounds
    above 0)."""
    def part(k: str, v: float) -> str:
        extra = ""
        if k == "eval" and float(f"{beside:{fmt}}"):
            extra = f" ({beside:{fmt}} s of it beside training)"
        elif k == "model" and float(f"{ensemble:{fmt}}"):
            extra = f" ({ensemble:{fmt}} s of it the filter ensemble)"
        return f"{k} {v:{fmt}} s{extra}"

    return ", ".join(part(k, v) for k, v in secs.items())


def write_report(run: RunDir, title: str, timings: dict[str, float] | None = None) -> Path:
    rows = cycle_rows(run)
    parts = [f"# {title}", "", "Evaluation after each cycle on random initial states (classical robustness).", "",
             table_markdown(rows), ""]
    collected = collection_rows(run)
    if collected:
        parts += ["System runs (collection): the runs that made the data, on the robot (cycle 0: initial "
                  "exploration; then policy + filter), by the barrier rows on their real states.", "",
                  collection_markdown(collected), ""]
    if rows:
        last = rows[-1].modes.get("cbf") or ModeStats(0.0, 0.0, 0.0, 0, 0)
        parts += [f"Per-step execution (last cycle, with filter): policy {last.policy_ms_median:.3f} ms "
                  f"median; filter {last.filter_ms_median:.3f} ms median, "
                  f"{last.filter_ms_p99:.3f} ms p99; infeasible filter steps "
                  f"{last.infeasible_steps}.", ""]
    if timings:
        secs = {k: v for k, v in timings.items() if k not in (BESIDE, ENSEMBLE)}
        parts += ["Wall time per phase: " + phases(secs, timings.get(BESIDE, 0.0), ".1f",
                                                   timings.get(ENSEMBLE, 0.0)), ""]
    plots = sorted(run.plots.glob("*.png"))
    parts += [f"![{p.stem}](plots/{p.name})" for p in plots]
    path = run.path / "report.md"
    text = "\n".join(parts) + "\n"
    if not (path.is_file() and path.read_text() == text):  # unchanged: no write at all
        atomic_write_text(path, text)
    return path


def spread_markdown(runs: list[list[CycleEval]]) -> str:
    """Per cycle: mean (min-max) across runs of success, unsafe and mean robustness, both modes."""
    head = ("| cycle | runs | w/ CBF success | w/ CBF unsafe | w/ CBF mean rho | w/o CBF success | w/o CBF unsafe "
            "| w/o CBF mean rho | system runs |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    cycles = sorted({r.cycle for rs in runs for r in rs})
    for c in cycles:
        rows = [r for rs in runs for r in rs if r.cycle == c]

        def agg(mode: str, key: str, pct: bool, rows: list[CycleEval] = rows) -> str:
            vals = [getattr(r.modes[mode], key) for r in rows if mode in r.modes]
            if not vals:
                return "-"
            lo, hi, mean = min(vals), max(vals), sum(vals) / len(vals)
            if pct:
                return f"{100 * mean:.0f}% ({100 * lo:.0f}-{100 * hi:.0f})"
            return f"{mean:+.4f} ({lo:+.3f}..{hi:+.3f})"

        sr = [r.system_runs for r in rows]
        lines.append(f"| {c} | {len(rows)} | {agg('cbf', 'success_rate', True)} | {agg('cbf', 'unsafe_rate', True)} | "
                     f"{agg('cbf', 'mean_robustness', False)} | {agg('no_cbf', 'success_rate', True)} | "
                     f"{agg('no_cbf', 'unsafe_rate', True)} | {agg('no_cbf', 'mean_robustness', False)} | "
                     f"{min(sr)}-{max(sr)} |")
    return "\n".join(lines)


def phase_line(run: RunDir) -> str:
    """Wall time per phase (from metrics.jsonl) and the last cycle's per-step latencies."""
    secs: dict[str, float] = {}
    beside = 0.0  # seconds of background evaluation that ran beside training: not added to the total
    ensemble = 0.0  # the filter ensemble's fits, inside the model steps
    for m in run.metrics():
        if m.get("event") == "step":
            secs[m["step"]] = secs.get(m["step"], 0.0) + float(m["seconds"])
            beside += float(m.get("overlapped") or 0.0)
        elif m.get("event") == "model":
            ensemble += float(m.get("ensemble_seconds") or 0.0)
    total = sum(secs.values()) - beside
    text = "wall time: " + phases(secs, beside, ".0f", ensemble) + f"; total {total / 60:.1f} min"
    rows = cycle_rows(run)
    if rows and "cbf" in rows[-1].modes:
        c = rows[-1].modes["cbf"]
        text += (f". Per step (last cycle, with filter): policy {c.policy_ms_median:.3f} ms median; filter "
                 f"{c.filter_ms_median:.3f} ms median, {c.filter_ms_p99:.3f} ms p99")
    return text
