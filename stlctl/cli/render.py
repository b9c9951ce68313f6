"""How the commands draw things: progress bars, the evaluation table, the settings listing."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from rich.markup import escape
from rich.table import Table

from stlctl.cli.app import err

if TYPE_CHECKING:
    from rich.progress import Progress

    from stlctl.loop.evaluate import CycleEval
    from stlctl.settings import Row


class RichProgress:
    """A rich progress bar (with ETA) per long step: what the loop's ``Progress`` protocol asks for."""

    def __init__(self, progress: Progress) -> None:
        self.p = progress

    def task(self, label: str, total: int | None) -> Callable[..., None]:
        tid = self.p.add_task(label, total=total)

        def advance(n: int = 1, status: str | None = None) -> None:
            if status:  # the step's latest numbers (model loss, policy objective) beside its label
                self.p.update(tid, description=f"{label} [dim]{escape(status)}[/dim]")
            self.p.advance(tid, n)
            t = self.p.tasks[tid]
            if t.total is not None and t.completed >= t.total:
                self.p.update(tid, completed=t.total)

        return advance


@contextmanager
def progress_bars() -> Iterator[Any]:
    """Bars on stderr while the block runs; plain progress lines (at most one per phase every 10 s)
    when stderr is not a terminal (logs, nohup, CI): :mod:`stlctl.cli.plain_progress`."""
    if not err.is_terminal:
        import sys

        from stlctl.cli.plain_progress import PlainProgress

        plain = PlainProgress(sys.stderr)
        try:
            yield plain
        except BaseException:
            plain.close(stopped=True)
            raise
        plain.close()
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    cols = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            TextColumn("eta"), TimeRemainingColumn()]
    with Progress(*cols, console=err, transient=False, disable=not err.is_terminal) as p:
        yield RichProgress(p)


def eval_table(rec: CycleEval, title: str) -> Table:
    """The paper's Table I columns of one evaluation, with and without the filter."""
    t = Table(title=title, title_justify="left")
    for col in ("mode", "success", "unsafe", "mean robustness", "e-stops", "policy ms", "filter ms (med/p99)"):
        t.add_column(col, justify="right")
    for mode, label in (("cbf", "with CBF"), ("no_cbf", "without CBF")):
        m = rec.modes.get(mode)
        if m is None:
            continue
        filt = f"{m.filter_ms_median:.2f} / {m.filter_ms_p99:.2f}" if mode == "cbf" else "-"
        t.add_row(label, f"{100 * m.success_rate:.0f}%", f"{100 * m.unsafe_rate:.0f}%",
                  f"{m.mean_robustness:+.4f}", str(m.estops), f"{m.policy_ms_median:.3f}", filt)
    return t


def eval_json(rec: CycleEval) -> dict[str, Any]:
    """``stlctl eval --json``: the three headline numbers per mode and the data size."""
    keys = ("success_rate", "unsafe_rate", "mean_robustness")
    doc: dict[str, Any] = {m: {k: getattr(s, k) for k in keys} for m, s in rec.modes.items()}
    doc.update(system_runs=rec.system_runs, transitions=rec.transitions, cycle=rec.cycle)
    return doc


def settings_table(rows: list[Row], changed_only: bool = False) -> Table:
    """Every setting: key, value (bold where it differs from the default), default, help."""
    t = Table(title="training settings (--set KEY=VALUE, --preset NAME; a descriptor's train: section)",
              title_justify="left")
    for col in ("key", "value", "default", "help"):
        t.add_column(col, overflow="fold")
    for r in rows:
        if changed_only and not r.changed:
            continue
        value = f"[bold]{escape(repr(r.value))}[/bold]" if r.changed else escape(repr(r.value))
        t.add_row(r.key, value, escape(repr(r.default)), escape(r.help))
    return t
