"""``stlctl train / collect / train-model / train-policy / eval / report / settings``: training runs."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from stlctl.cli.app import PresetOpt, RobotOpt, SetOpt, app, boundary, err, out
from stlctl.cli.render import eval_json, eval_table, progress_bars, settings_table

RunArg = Annotated[Path, typer.Argument(help="Run directory.")]


def _overrides(sets: list[str] | None, preset: str | None = None, **options: Any) -> dict[str, Any]:
    """``--preset``'s settings, then ``--set`` items and the dedicated options (``--seed``, ...) on top,
    as one override mapping (applied after the robot's ``train:`` section): what ``stlctl.train`` builds."""
    from stlctl.api.learn import overrides
    from stlctl.settings import parse_sets

    return overrides(parse_sets(sets or []), preset, **options)


@app.command()
def train(
    spec: Annotated[Path | None, typer.Argument(help="The .stl file (omit with --resume).")] = None,
    robot: RobotOpt = None,
    run_dir: Annotated[Path | None, typer.Option(
        "--run", help="Run directory (default runs/<date>_<spec>_<robot>_s<seed>).")] = None,
    cycles: Annotated[int | None, typer.Option(help="Cycles of model -> policy -> collect -> evaluate.")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of everything; the same seed gives the same numbers.")] = None,
    device: Annotated[str | None, typer.Option(help="cpu or cuda (model and policy training).")] = None,
    resume: Annotated[Path | None, typer.Option(
        help="Continue this run directory from its last finished step.")] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing run directory.")] = False,
    sets: SetOpt = None,
    preset: PresetOpt = None,
    tensorboard: Annotated[bool, typer.Option("--tensorboard", help="Also write the learning curves and each "
                                              "cycle's evaluation to RUN/tensorboard (extra [tb]).")] = False,
) -> None:
    """The whole loop: initial data, then cycles of model -> policy -> collect (with the CBF filter) ->
    evaluate, printing the paper's Table I after each cycle. Writes a run directory."""
    with boundary(resume or run_dir):
        from stlctl.api import training as api
        from stlctl.settings import SettingsError

        if resume is not None:
            from stlctl.api.resume import refuse_with_resume, resume_run

            refuse_with_resume(resume, SPEC=spec, **{"--robot": robot, "--run": run_dir, "--seed": seed,
                                                     "--device": device, "--set": sets, "--force": force,
                                                     "--preset": preset})
            from stlctl.runlock import hold

            hold(resume)  # one writer per run directory (before anything is written)
            ctx = resume_run(resume, cycles)
        else:
            if spec is None or robot is None:
                raise SettingsError("give a SPEC and --robot, or --resume RUN")
            ctx = api.new_run(spec, robot, run_dir, _overrides(sets, preset, seed=seed, cycles=cycles, device=device),
                              force)
        out.print(f"run directory: [bold]{escape(str(ctx.run.path))}[/bold]")  # a robot named x[v2]
        from stlctl.robots.urdf_stability import damping_warnings

        for note in damping_warnings(ctx.robot):  # once, before the first physics step (stderr, as check)
            err.print(f"warning: {note}", markup=False)
        tb = None
        if tensorboard:
            from stlctl.api import tensorboard as tb_api

            tb = tb_api.writer(ctx.run.path)

        def on_eval(rec: api.CycleEval) -> None:
            if tb is not None:
                tb_api.write_cycle(tb, ctx.run, rec)
            pred = rec.predicted_success
            pred_txt = f"; predicted success under the model {100 * pred:.0f}%" if pred is not None else ""
            out.print(eval_table(rec, f"cycle {rec.cycle}: {rec.system_runs} system runs, "
                                      f"{rec.transitions} transitions{pred_txt}"))

        with progress_bars() as prog:
            ctx.progress = prog
            report = api.train(ctx, on_eval)
        out.print(api.cycle_table(ctx), markup=False, soft_wrap=True)
        out.print(f"report: {report}", markup=False)


@app.command()
def collect(
    spec: Annotated[Path | None, typer.Argument(help="The .stl file (not needed when --run names an existing "
                                                     "run).")] = None,
    robot: RobotOpt = None,
    run_dir: Annotated[Path | None, typer.Option("--run", help="Run directory to create or continue.")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of everything.")] = None,
    sets: SetOpt = None,
    preset: PresetOpt = None,
) -> None:
    """Run the system: the initial random-control runs for a new run directory, or, for a run whose
    latest policy has no data yet, N_s runs of that policy through the filter."""
    with boundary(run_dir):
        from stlctl.api import training as api

        if run_dir is not None and (run_dir / "state.json").exists():  # an existing run keeps its settings
            from stlctl.api.resume import refuse_for_existing

            refuse_for_existing(run_dir, spec, **{"--robot": robot, "--seed": seed, "--set": sets, "--preset": preset})
        with progress_bars() as prog:
            ctx = api.open_or_new_run(spec, robot, run_dir, _overrides(sets, preset, seed=seed), prog)
            from stlctl.runlock import hold

            hold(ctx.run.path)  # one writer per run directory
            api.step(ctx, "init", "collect")
        out.print(f"{ctx.run.path}: {len(ctx.run.data_files())} system runs", soft_wrap=True, markup=False)


def _one_step(run_dir: Path, kind: str) -> None:
    with boundary(run_dir):
        from stlctl.api import training as api

        with progress_bars() as prog:
            from stlctl.runlock import hold

            ctx = api.open_run(run_dir, prog)
            hold(ctx.run.path)  # one writer per run directory
            done = api.step(ctx, kind)
        out.print(f"done: {', '.join(s.name for s in done) or 'nothing left'}", soft_wrap=True)


@app.command("train-model")
def train_model_cmd(run_dir: RunArg) -> None:
    """Train the dynamics model of the next cycle on all data in the run (warm start)."""
    _one_step(run_dir, "model")


@app.command("train-policy")
def train_policy_cmd(run_dir: RunArg) -> None:
    """Improve the policy through the latest model (Alg. 2)."""
    _one_step(run_dir, "policy")


@app.command("eval")
def eval_cmd(
    run_dir: RunArg,
    episodes: Annotated[int | None, typer.Option(help="Random initial states (each run with and without the "
                                                      "filter); default: the run's eval_episodes.")] = None,
    cycle: Annotated[int | None, typer.Option(help="Cycle whose model and policy to use (default: the last).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    workers: Annotated[int | None, typer.Option(help="Worker processes (0 = automatic, 1 = none; default: the "
                                                     "run's eval_workers). The numbers do not depend on it.")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Keep every episode here: episodes.json (initial "
                                                 "state, robustness, satisfied, unsafe, e-stop, filter corrections) "
                                                 "and one CSV per episode that stlctl monitor reads; not "
                                                 "recorded as the run's step).")] = None,
) -> None:
    """Success / unsafe / mean robustness on the system, with and without the CBF filter. When this is
    the run's next step (the cycle's evaluation with the run's number of episodes), it is recorded as it
    (unless another command is writing the run)."""
    with boundary(run_dir):
        from stlctl.api import training as api

        with progress_bars() as prog:
            ctx = api.open_run(run_dir, prog)
            if out_dir is not None:
                from stlctl.api.results import evaluate_to

                rec, recorded = evaluate_to(ctx, out_dir, cycle, episodes, workers), False
            else:
                rec, recorded = api.evaluate_run(ctx, cycle, episodes, workers)
        if as_json:
            from stlctl.api.jsonout import dumps

            doc = eval_json(rec)
            doc["collection"] = api.collection(ctx, rec.cycle)  # the runs that made cycle rec.cycle's data, and its own
            sys.stdout.write(dumps(doc, indent=2) + "\n")
            return
        n = episodes or ctx.cfg.eval_episodes
        out.print(eval_table(rec, f"{escape(str(ctx.run.path))} cycle {rec.cycle}: {n} initial states; "
                                  f"{rec.system_runs} system runs, {rec.transitions} transitions"))
        if recorded:
            out.print(f"recorded as step eval:{rec.cycle}", soft_wrap=True)
        if out_dir is not None:
            out.print(f"episodes: {out_dir}/episodes.json and one CSV each (stlctl report {run_dir} --episodes "
                      f"{out_dir} lists the failed ones)", soft_wrap=True, markup=False)


@app.command("report")
def report_cmd(
    runs: Annotated[list[Path], typer.Argument(help="Run directories (e.g. the same task with several seeds), "
                                              "or one `stlctl sweep` folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON (every cycle's evaluation, wall time per "
                                          "phase) instead of Markdown.")] = False,
    episodes_dir: Annotated[Path | None, typer.Option("--episodes", help="An `stlctl eval --out` directory: also "
                                                      "list its failed episodes and their CSVs.")] = None,
) -> None:
    """Per-cycle tables (Markdown, the paper's Table I form) of one or more runs, their wall time per
    phase and step latencies, and their spread across runs (seeds)."""
    with boundary():
        from stlctl.api.sweep import is_sweep, sweep_report
        from stlctl.api.training import report_text

        if len(runs) == 1 and is_sweep(runs[0]):  # a sweep folder: per grid point, over seeds
            if as_json or episodes_dir is not None:
                from stlctl.api.sweep import SweepError

                raise SweepError(f"{runs[0]} is a sweep folder: `stlctl report {runs[0]}` prints its tables and "
                                 "writes sweep_report.csv (--json and --episodes read run directories)")
            text, csv_path = sweep_report(runs[0])
            out.print(text, markup=False, soft_wrap=True)
            out.print(f"\nCSV: {csv_path}", markup=False)
            return
        if len(runs) > 1 and (folder := next((r for r in runs if is_sweep(r)), None)) is not None:
            from stlctl.api.sweep import SweepError  # was: "FOLDER is incomplete: config.yaml is missing"

            raise SweepError(f"{folder} is a sweep folder: report it alone (stlctl report {folder}); the other "
                             "arguments are run directories")
        if as_json:
            from stlctl.api.jsonout import dumps
            from stlctl.api.scripting import report_doc

            doc = report_doc(runs)
            if episodes_dir is not None:
                from stlctl.api.results import failed_episodes

                doc = {"runs": doc, "failed_episodes": failed_episodes(episodes_dir)}
            sys.stdout.write(dumps(doc, indent=2) + "\n")
            return

        out.print(report_text(runs), markup=False, soft_wrap=True)
        if episodes_dir is not None:
            from stlctl.api.results import failed_episodes

            failed = failed_episodes(episodes_dir)
            out.print(f"\nfailed episodes in {episodes_dir}: {len(failed)}", markup=False, soft_wrap=True)
            for f in failed:
                why = "e-stop" if f["estop_step"] is not None else ("unsafe" if f["unsafe"] else "task not met")
                out.print(f"  {f['mode']} #{f['episode']}: robustness {f['robustness']:+.4g} ({why}): {f['csv']}",
                          markup=False, soft_wrap=True)


@app.command("settings")
def settings_cmd(
    robot: RobotOpt = None,
    sets: SetOpt = None,
    preset: PresetOpt = None,
    changed: Annotated[bool, typer.Option("--changed", help="Only the settings that differ from the defaults.")]
    = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """Every training setting with its default, its value (for --robot's train: section and --set
    overrides, checked as train would) and what it does."""
    with boundary():
        from stlctl.api.training import settings_rows

        rows = settings_rows(robot, _overrides(sets, preset))
        if as_json:
            doc = [{"key": r.key, "value": r.value, "default": r.default, "help": r.help}
                   for r in rows if r.changed or not changed]
            from stlctl.api.jsonout import dumps

            sys.stdout.write(dumps(doc, indent=2) + "\n")
            return
        out.print(settings_table(rows, changed))
