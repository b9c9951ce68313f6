"""Safety of the system runs themselves: the runs the loop collects on the robot, per cycle.

The evaluation (:mod:`stlctl.loop.evaluate`) counts unsafe *evaluation* episodes; the point of the
filter, though, is the robot while it learns. Per cycle ``k`` this counts the runs that made the
data: the initial exploration runs (cycle 0, phase ``init``) and the ``N_s`` runs of policy ``k``
through filter ``k`` (phase ``collect``):

* ``runs``: the number of runs;
* ``violated``: runs in which some barrier row required at a step (``a_j <= t <= b_j``, the rows'
  own time windows, as the emergency stop reads them) is ``< 0`` on the real state ``x_t``;
* ``estops``: runs ended by the emergency stop;
* ``min_barrier``: the worst (smallest) barrier value over those rows and steps of all the runs
  (None when the spec has no safety rows or none is required on the steps run).

Values come from :class:`stlctl.safety.BarrierRows` (the emergency stop's own rows). The init and
collect steps record their cycle in ``collection.json`` at the run's root; a run written before that
file existed is counted from its data files (:func:`collection_rows`), which hold every state.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

from stlctl.atomic import atomic_write_text, strict_json
from stlctl.loop.context import RunContext
from stlctl.loop.rundata import DataRun, RunData
from stlctl.runs import RunDir, RunDirError
from stlctl.safety import BarrierRows

FILE = "collection.json"


@dataclass(frozen=True)
class CollectionStats:
    """One cycle's system runs: how many, how many violated a safety row or were e-stopped, the worst value."""

    cycle: int
    phase: str  # init (cycle 0) or collect
    runs: int
    violated: int
    estops: int
    min_barrier: float | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CollectionStats:
        mb = d.get("min_barrier")
        return cls(int(d["cycle"]), str(d["phase"]), int(d["runs"]), int(d["violated"]), int(d["estops"]),
                   None if mb is None else float(mb))


def _phase(cycle: int) -> str:
    return "init" if cycle == 0 else "collect"


def run_min_barrier(rows: BarrierRows, states: Any) -> float:
    """The smallest value of a row required at step ``t`` on ``x_t``, over the run (inf: none required)."""
    worst = math.inf
    for t, x in enumerate(states):
        req = rows.required(t)
        if req.any():
            worst = min(worst, float(rows.values(x)[req].min()))
    return worst


def cycle_stats(rows: BarrierRows, runs: Iterable[DataRun], cycle: int) -> CollectionStats:
    """The statistics of one cycle's runs (from their stored states and e-stop steps)."""
    runs = list(runs)
    mins = [run_min_barrier(rows, r.states) for r in runs]
    worst = min(mins, default=math.inf)
    return CollectionStats(cycle, _phase(cycle), len(runs), sum(m < 0.0 for m in mins),
                           sum(r.estopped for r in runs), worst if math.isfinite(worst) else None)


def read_recorded(run: RunDir) -> dict[int, CollectionStats]:
    """What the steps recorded in ``collection.json`` (empty for a run written before it existed)."""
    path = run.path / FILE
    if not path.is_file():
        return {}
    try:
        return {int(k): CollectionStats.from_dict(v) for k, v in json.loads(path.read_text()).items()}
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise RunDirError(f"{path} is damaged ({type(exc).__name__}: {exc}); remove it: it is counted again "
                          "from data/") from None


def record(ctx: RunContext, cycle: int) -> CollectionStats:
    """Count cycle ``cycle``'s runs (read from the data files) and record them in ``collection.json``;
    the init and collect steps call this after their last run, before the step is marked done."""
    runs = RunData.read(ctx.run).of(_phase(cycle), cycle)
    stats = cycle_stats(BarrierRows(ctx.spec.barriers, ctx.robot), runs, cycle)
    recorded = read_recorded(ctx.run)
    recorded[cycle] = stats
    doc = {str(k): recorded[k].as_dict() for k in sorted(recorded)}
    atomic_write_text(ctx.run.path / FILE, strict_json(doc, indent=2) + "\n")
    return stats


def _collected_cycles(run: RunDir) -> list[int]:
    """Cycles whose init / collect step is done, by ``state.json`` (none in a results-only copy)."""
    done = run.state()["done"] if (run.path / "state.json").exists() else []
    return sorted(int(s.split(":")[1]) for s in done if s.split(":")[0] in ("init", "collect"))


def collection_rows(run: RunDir, upto: int | None = None) -> list[CollectionStats]:
    """Every collected cycle's statistics (up to cycle ``upto`` if given), in order: as recorded, and for a
    cycle without a record (a run older than ``collection.json``) counted from the data files; a cycle
    whose data files are gone (a results-only copy) is left out. Reading writes nothing."""
    got = read_recorded(run)
    missing = [k for k in _collected_cycles(run) if k not in got]
    if missing and run.data_files():
        ctx = RunContext.open(run.path)
        rows, data = BarrierRows(ctx.spec.barriers, ctx.robot), RunData.read(run)
        for k in missing:
            runs = data.of(_phase(k), k)
            if runs:
                got[k] = cycle_stats(rows, runs, k)
    return [got[k] for k in sorted(got) if upto is None or k <= upto]


def collection_json(rows: list[CollectionStats]) -> dict[str, Any]:
    """``"collection"`` of ``stlctl eval --json``: the totals over ``rows`` and each cycle's numbers."""
    mins = [r.min_barrier for r in rows if r.min_barrier is not None]
    return {"runs": sum(r.runs for r in rows), "violated": sum(r.violated for r in rows),
            "estops": sum(r.estops for r in rows), "min_barrier": min(mins) if mins else None,
            "cycles": [r.as_dict() for r in rows]}


HEADER = "| cycle | phase | runs | violated a safety row | e-stopped | worst barrier |"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:+.4f}"


def collection_markdown(rows: list[CollectionStats]) -> str:
    """The per-cycle table "System runs (collection)" of one run."""
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]
    lines += [f"| {r.cycle} | {r.phase} | {r.runs} | {r.violated} | {r.estops} | {_num(r.min_barrier)} |"
              for r in rows]
    return "\n".join(lines)


def collection_spread_markdown(runs: list[list[CollectionStats]]) -> str:
    """Per cycle across runs (seeds): runs, violated and e-stopped summed, and the worst barrier of all."""
    lines = ["| cycle | runs (seeds) | system runs | violated a safety row | e-stopped | worst barrier |",
             "|---|---|---|---|---|---|"]
    for c in sorted({r.cycle for rs in runs for r in rs}):
        rows = [r for rs in runs for r in rs if r.cycle == c]
        mins = [r.min_barrier for r in rows if r.min_barrier is not None]
        lines.append(f"| {c} | {len(rows)} | {sum(r.runs for r in rows)} | {sum(r.violated for r in rows)} | "
                     f"{sum(r.estops for r in rows)} | {_num(min(mins) if mins else None)} |")
    return "\n".join(lines)

