"""Training runs as the command line (and a script) uses them: create, resume, step, evaluate, report.

Each function here is one user-level action on a run directory; it validates everything it is
given before any work starts (all settings, the device, the spec against the robot) and raises
:class:`~stlctl.errors.UserError` subclasses for anything the user can fix. Printing is the
caller's business: these return data (:class:`~stlctl.loop.context.RunContext`, the steps run,
:class:`~stlctl.loop.evaluate.CycleEval`, report text).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stlctl.loop.config import TrainConfig, resolve
from stlctl.loop.context import Progress, RunContext
from stlctl.loop.evaluate import CycleEval
from stlctl.loop.plan import Step, advance, pending
from stlctl.robots.descriptor import RobotSpec, load_robot
from stlctl.settings import Row, SettingsError, describe
from stlctl.spec import load_spec

__all__ = ["CycleEval", "RunContext", "Step", "collection", "cycle_table", "evaluate_run", "new_run", "open_run",
           "open_or_new_run", "report_text", "run_settings", "settings_rows", "step", "train"]


def run_settings(robot: RobotSpec, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """Defaults < the descriptor's ``train:`` section < ``overrides``, every value checked, including
    what only the robot can tell (the filter's weights per control, a CUDA device being there)."""
    cfg = resolve(robot.train, f"{robot.path}: train")
    cfg = resolve(overrides, "", cfg)
    cfg.cbf.weight_vector(robot.n_control)
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise SettingsError("device cuda: no CUDA device is available here (torch.cuda.is_available() is False)")
    return cfg


def settings_rows(robot: str | Path | None = None, overrides: dict[str, Any] | None = None) -> list[Row]:
    """Every training setting: key, default, value resolved for ``robot`` and ``overrides``, help."""
    cfg = run_settings(load_robot(robot), overrides) if robot is not None else resolve(overrides, "")
    return describe(cfg, TrainConfig())


def new_run(spec_path: Path, robot: str | Path, run_dir: Path | None = None,
            overrides: dict[str, Any] | None = None, force: bool = False,
            progress: Progress | None = None) -> RunContext:
    """A new run directory for ``spec_path`` (a file or a packaged spec's name) on ``robot``."""
    from stlctl.loop.config import to_dict
    from stlctl.resources import find_spec
    from stlctl.runs import RUNS_DIR, RunDir, default_run_name

    spec_path = find_spec(spec_path) or Path(spec_path)
    rob = load_robot(robot)
    cfg = run_settings(rob, overrides)
    spec = load_spec(spec_path, rob, max_steps=cfg.run_steps or None)
    path = run_dir or RUNS_DIR / default_run_name(spec.name, rob.name, cfg.seed)
    run = RunDir.create(path, {"spec": str(spec_path), "robot": rob.name, "train": to_dict(cfg)}, spec_path,
                        rob.path, force)
    return RunContext(run, spec, rob, cfg, progress)


def open_run(run_dir: Path, progress: Progress | None = None) -> RunContext:
    """An existing run directory, with the spec, robot and settings it was created with."""
    return RunContext.open(run_dir, progress)


def open_or_new_run(spec_path: Path | None, robot: str | Path | None, run_dir: Path | None,
                    overrides: dict[str, Any] | None = None, progress: Progress | None = None) -> RunContext:
    """``run_dir`` if it is a run directory already (no spec needed), else a new one (which needs the spec
    and ``robot``)."""
    if run_dir is not None and (run_dir / "state.json").exists():
        return open_run(run_dir, progress)
    if spec_path is None:
        raise SettingsError("a new run needs a SPEC (or --run naming an existing run directory)")
    if robot is None:
        raise SettingsError("--robot is required for a new run")
    return new_run(spec_path, robot, run_dir, overrides, progress=progress)


def train(ctx: RunContext, on_eval: Callable[[CycleEval], None] | None = None) -> Path:
    """Every pending step of the run; ``report.md`` rewritten after each evaluation. Returns its path."""
    from stlctl.loop.report import write_report

    title = f"{ctx.spec.name} on {ctx.robot.name}"

    def evaluated(rec: CycleEval) -> None:
        write_report(ctx.run, title, ctx.timings)
        if on_eval is not None:
            on_eval(rec)

    ran = advance(ctx, on_eval=evaluated)
    report = ctx.run.path / "report.md"
    if not ran and report.exists():  # a finished run resumed: nothing to add (and a full disk stays untouched)
        return report
    return write_report(ctx.run, title, ctx.timings)


def step(ctx: RunContext, *kinds: str) -> list[Step]:
    """The run's next step, if it is of one of ``kinds`` (else a StepOrderError naming it)."""
    return advance(ctx, kinds, 1)


def evaluate_run(ctx: RunContext, cycle: int | None = None, episodes: int | None = None,
                 workers: int | None = None) -> tuple[CycleEval, bool]:
    """Cycle ``cycle`` (default: the last trained) on the system, with and without the filter.

    When that is exactly the run's next planned step (its cycle's evaluation, with the run's own
    number of episodes), it is recorded as that step (``eval.json``, plots, the step marked done),
    so the single-step commands can carry a run through every cycle; otherwise (or while another
    process holds the run's lock, e.g. a ``train`` of it) nothing is written.
    Returns the evaluation and whether it was recorded."""
    from stlctl.loop.steps import evaluate_cycle

    if workers is not None:
        ctx = dataclasses.replace(ctx, cfg=dataclasses.replace(ctx.cfg, eval_workers=workers))
    if episodes is not None and episodes < 1:
        raise SettingsError(f"--episodes must be at least 1, got {episodes}")
    k = ctx.trained_cycle(cycle)
    episodes = episodes or ctx.cfg.eval_episodes
    todo = pending(ctx)
    if (todo and todo[0] == Step("eval", k) and episodes == ctx.cfg.eval_episodes and _locked(ctx)
            and pending(ctx)[:1] == [Step("eval", k)]):  # still the next step once locked
        recorded: list[CycleEval] = []
        advance(ctx, ("eval",), 1, on_eval=recorded.append)
        return recorded[0], True
    return evaluate_cycle(ctx, k, episodes)[0], False


def _locked(ctx: RunContext) -> bool:
    """Take the run's lock to record a step; False (evaluate, record nothing) while a trainer holds
    it: two processes marking steps in one state.json would drop each other's marks."""
    from stlctl.runlock import RunInUseError, hold

    try:
        hold(ctx.run.path)
    except RunInUseError:
        return False
    return True


def cycle_table(ctx: RunContext) -> str:
    """The run's per-cycle table (Markdown, the paper's Table I form)."""
    from stlctl.loop.report import cycle_rows, table_markdown

    return table_markdown(cycle_rows(ctx.run))


def report_text(run_dirs: list[Path]) -> str:
    """Per-cycle Markdown tables of runs (evaluation; safety of the collected system runs), their wall
    time per phase, and (several runs) the spread."""
    from stlctl.loop.collection import collection_markdown, collection_rows, collection_spread_markdown
    from stlctl.loop.report import cycle_rows, open_results, phase_line, spread_markdown, table_markdown

    opened = [open_results(r) for r in run_dirs]
    parts, all_rows, all_collected = [], [], []
    for run in opened:
        rows, collected = cycle_rows(run), collection_rows(run)
        all_rows.append(rows)
        all_collected.append(collected)
        seed = (run.config().get("train") or {}).get("seed", "?")
        parts += [f"\n{run.path} (seed {seed})", table_markdown(rows), phase_line(run)]
        if collected:
            parts += ["system runs (collection):", collection_markdown(collected)]
    # The spread is over the seeds of one task: runs of other specs or robots get a spread each (a mean
    # of fire-fighting's and the point mass's success rates would read as one task's spread).
    tasks: dict[tuple[str, str], list[int]] = {}
    for i, run in enumerate(opened):
        cfg = run.config()
        tasks.setdefault((Path(str(cfg.get("spec") or "?")).stem, str(cfg.get("robot") or "?")), []).append(i)
    for (spec, robot), idx in tasks.items() if len(opened) > 1 else ():
        if len(idx) < 2:
            continue
        head = "across runs" if len(tasks) == 1 else f"across runs of {spec} on {robot}"
        parts += [f"\n{head}: mean (min-max)", spread_markdown([all_rows[i] for i in idx])]
        if any(all_collected[i] for i in idx):
            parts += [f"system runs (collection) {head}: summed; worst barrier of all",
                      collection_spread_markdown([all_collected[i] for i in idx])]
    if len(tasks) > 1 and all(len(idx) < 2 for idx in tasks.values()):
        parts.append("\nno spread across runs: each run is of another spec or robot")
    return "\n".join(parts)


def collection(ctx: RunContext, upto: int | None = None) -> dict[str, Any]:
    """The safety of the run's collected system runs (``"collection"`` of ``stlctl eval --json``): totals
    over cycles 0 (initial exploration) to ``upto`` (default: all) and each cycle's numbers."""
    from stlctl.loop.collection import collection_json, collection_rows

    return collection_json(collection_rows(ctx.run, upto))
