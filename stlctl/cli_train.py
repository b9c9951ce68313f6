"""``stlctl train / collect / train-model / train-policy / eval``: the learning loop's commands."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from stlctl.cli import DtOpt, RobotOpt, app, err, out  # noqa: F401 - DtOpt kept for symmetry


class RichProgress:
    """A rich progress bar (with ETA) per long step."""

    def __init__(self, progress: Progress) -> None:
        self.p = progress

    def task(self, label: str, total: int | None) -> Callable[[int], None]:
        tid = self.p.add_task(label, total=total)

        def advance(n: int = 1) -> None:
            self.p.advance(tid, n)
            t = self.p.tasks[tid]
            if t.total is not None and t.completed >= t.total:
                self.p.update(tid, completed=t.total)

        return advance


@contextmanager
def _progress() -> Iterator[RichProgress]:
    cols = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            TextColumn("eta"), TimeRemainingColumn()]
    with Progress(*cols, console=err, transient=False, disable=not err.is_terminal) as p:
        yield RichProgress(p)


@contextmanager
def _loop_errors(run_path: Path | None = None) -> Iterator[None]:
    from stlctl.cli import _user_errors
    from stlctl.learn.checkpoint import CheckpointError
    from stlctl.learn.model import ModelDivergedError
    from stlctl.runs import RunDirError

    try:
        with _user_errors():
            yield
    except (RunDirError, CheckpointError, ValueError) as exc:
        err.print(f"error: {exc}", markup=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except ModelDivergedError as exc:
        err.print(f"error: {exc}\nThe last finished checkpoint is kept; fix the settings and resume.",
                  markup=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        where = f" with: stlctl train --resume {run_path}" if run_path else ""
        err.print(f"\ninterrupted; finished steps are saved, continue{where}", markup=False, soft_wrap=True)
        raise typer.Exit(130) from None


def parse_sets(sets: list[str]) -> dict[str, Any]:
    """``["model.lr=1e-3", "cycles=3"]`` -> nested dict, values parsed as YAML scalars."""
    out: dict[str, Any] = {}
    for item in sets:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. --set improve.n_rollouts=100")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = yaml.safe_load(value)
    return out


def table_for(res: dict[str, Any], title: str) -> Table:
    t = Table(title=title, title_justify="left")
    for col in ("mode", "success", "unsafe", "mean robustness", "e-stops", "policy ms", "filter ms (med/p99)"):
        t.add_column(col, justify="right")
    for mode, label in (("cbf", "with CBF"), ("no_cbf", "without CBF")):
        if mode not in res:
            continue
        m = res[mode]
        filt = f"{m['filter_ms_median']:.2f} / {m['filter_ms_p99']:.2f}" if mode == "cbf" else "-"
        t.add_row(label, f"{100 * m['success_rate']:.0f}%", f"{100 * m['unsafe_rate']:.0f}%",
                  f"{m['mean_robustness']:+.4f}", str(m["estops"]), f"{m['policy_ms_median']:.3f}", filt)
    return t


def _load_context(run_path: Path):  # noqa: ANN202
    """Spec, robot and config from a run directory's own copies."""
    from stlctl.loop.config import from_dict
    from stlctl.robots.descriptor import load_robot
    from stlctl.runs import RunDir
    from stlctl.spec import load_spec

    run = RunDir.open(run_path)
    robot = load_robot(run.path / "robot.yaml")
    spec = load_spec(run.path / "spec.stl", robot)
    cfg = from_dict(run.config().get("train", {}))
    return run, spec, robot, cfg


def _new_run(spec_path: Path, robot_name: str, run_dir: Path | None, seed: int | None, cycles: int | None,
             device: str | None, sets: list[str], force: bool):  # noqa: ANN202
    from stlctl.loop.config import resolve, to_dict
    from stlctl.robots.descriptor import load_robot
    from stlctl.runs import RUNS_DIR, RunDir, default_run_name
    from stlctl.spec import load_spec

    robot = load_robot(robot_name)
    spec = load_spec(spec_path, robot)
    cfg = resolve(robot.train, f"{robot.path}: train")
    cli: dict[str, Any] = parse_sets(sets)
    for key, val in (("seed", seed), ("cycles", cycles), ("device", device)):
        if val is not None:
            cli[key] = val
    cfg = resolve(cli, "option", cfg)
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ValueError("--device cuda: no CUDA device is available here (torch.cuda.is_available() is False)")
    path = run_dir or RUNS_DIR / default_run_name(spec.name, robot.name, cfg.seed)
    run = RunDir.create(path, {"spec": str(spec_path), "robot": robot.name, "train": to_dict(cfg)}, spec_path,
                        robot.path, force)
    return run, spec, robot, cfg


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
    sets: Annotated[list[str] | None, typer.Option("--set", help="Override a setting, e.g. --set improve.n_rollouts=100"
                                                   " "
                                                   "(see config.yaml of a run for all keys).")] = None,
) -> None:
    """The whole loop: initial data, then cycles of model -> policy -> collect (with the CBF filter) ->
    evaluate, printing the paper's Table I after each cycle. Writes a run directory."""
    from stlctl.loop.cycles import Trainer
    from stlctl.loop.report import write_report

    with _loop_errors(resume or run_dir):
        if resume is not None:
            run, s, rob, cfg = _load_context(resume)
        else:
            if spec is None or robot is None:
                raise ValueError("give a SPEC and --robot, or --resume RUN")
            run, s, rob, cfg = _new_run(spec, robot, run_dir, seed, cycles, device, sets or [], force)
        out.print(f"run directory: [bold]{run.path}[/bold]")
        with _progress() as prog:
            trainer = Trainer(run, s, rob, cfg, prog)

            def on_eval(res: dict[str, Any]) -> None:
                pred = res.get("predicted_success")
                pred_txt = f"; predicted success under the model {100 * pred:.0f}%" if pred is not None else ""
                out.print(table_for(res, f"cycle {res['cycle']}: {res['system_runs']} system runs, "
                                         f"{res['transitions']} transitions{pred_txt}"))
                write_report(run, f"{s.name} on {rob.name}", trainer.timings)

            trainer.train(on_eval)
        report = write_report(run, f"{s.name} on {rob.name}", trainer.timings)
    from stlctl.loop.report import cycle_rows, table_markdown

    out.print(table_markdown(cycle_rows(run)), markup=False, soft_wrap=True)
    out.print(f"report: {report}")


@app.command()
def collect(
    spec: Annotated[Path, typer.Argument(help="The .stl file.")],
    robot: RobotOpt = None,
    run_dir: Annotated[Path | None, typer.Option("--run", help="Run directory to create or continue.")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of everything.")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", help="Override a setting (KEY=VALUE).")] = None,
) -> None:
    """Run the system: the initial random-control runs for a new run directory, or, for a run whose
    latest policy has no data yet, N_s runs of that policy through the filter."""
    from stlctl.loop.cycles import Trainer

    with _loop_errors(run_dir):
        if run_dir is not None and (run_dir / "state.json").exists():
            run, s, rob, cfg = _load_context(run_dir)
        else:
            if robot is None:
                raise ValueError("--robot is required for a new run")
            run, s, rob, cfg = _new_run(spec, robot, run_dir, seed, None, None, sets or [], False)
        with _progress() as prog:
            tr = Trainer(run, s, rob, cfg, prog)
            _next_steps(tr, ("init", "collect"), 1)
    out.print(f"{run.path}: {len(run.data_files())} system runs", soft_wrap=True)


def _next_steps(tr: Any, kinds: tuple[str, ...], count: int) -> list[str]:
    done = []
    for step, k in tr.plan():
        name = f"{step}:{k}"
        if tr.run.is_done(name):
            continue
        if step not in kinds:
            raise ValueError(f"the next step of {tr.run.path} is {step} (cycle {k}); run that first")
        getattr(tr, f"step_{step}")(*([] if step == "init" else [k]))
        tr.run.mark_done(name)
        done.append(name)
        if len(done) == count:
            break
    return done


def _one_step(run_dir: Path, kind: str) -> None:
    from stlctl.loop.cycles import Trainer

    with _loop_errors(run_dir):
        run, s, rob, cfg = _load_context(run_dir)
        with _progress() as prog:
            done = _next_steps(Trainer(run, s, rob, cfg, prog), (kind,), 1)
    out.print(f"done: {', '.join(done) or 'nothing left'}", soft_wrap=True)


@app.command("train-model")
def train_model_cmd(run_dir: Annotated[Path, typer.Argument(help="Run directory.")]) -> None:
    """Train the dynamics model of the next cycle on all data in the run (warm start)."""
    _one_step(run_dir, "model")


@app.command("train-policy")
def train_policy_cmd(run_dir: Annotated[Path, typer.Argument(help="Run directory.")]) -> None:
    """Improve the policy through the latest model (Alg. 2)."""
    _one_step(run_dir, "policy")


@app.command("eval")
def eval_cmd(
    run_dir: Annotated[Path, typer.Argument(help="Run directory.")],
    episodes: Annotated[int, typer.Option(help="Random initial states (each run with and without the filter).")] = 100,
    cycle: Annotated[int | None, typer.Option(help="Cycle whose model and policy to use (default: the last).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    workers: Annotated[int | None, typer.Option(help="Worker processes (0 = automatic, 1 = none; default: the "
                                                     "run's eval_workers). The numbers do not depend on it.")] = None,
) -> None:
    """Success / unsafe / mean robustness on the system, with and without the CBF filter."""
    import dataclasses

    from stlctl.loop.cycles import Trainer

    with _loop_errors(run_dir):
        run, s, rob, cfg = _load_context(run_dir)
        if workers is not None:
            cfg = dataclasses.replace(cfg, eval_workers=workers)
        cycles = sorted(int(p.name) for p in (run.path / "cycles").glob("[0-9][0-9][0-9]")
                        if (p / "policy.pt").exists() and (p / "model.pt").exists())
        if not cycles:
            raise ValueError(f"{run.path} has no trained policy yet (run stlctl train or train-policy)")
        k = cycle if cycle is not None else cycles[-1]
        if k not in cycles:
            raise ValueError(f"cycle {k} has no policy; cycles with one: {', '.join(map(str, cycles))}")
        with _progress() as prog:
            tr = Trainer(run, s, rob, cfg, prog)
            res, _ = tr.evaluate_cycle(k, episodes)
    if as_json:
        keys = ("success_rate", "unsafe_rate", "mean_robustness")
        doc = {m: {key: res[m][key] for key in keys} for m in ("cbf", "no_cbf")}
        doc.update(system_runs=res["system_runs"], transitions=res["transitions"], cycle=k)
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return
    out.print(table_for(res, f"{run.path} cycle {k}: {episodes} initial states; {res['system_runs']} system runs, "
                             f"{res['transitions']} transitions"))


@app.command("report")
def report_cmd(
    runs: Annotated[list[Path], typer.Argument(help="Run directories (e.g. the same task with several seeds).")],
) -> None:
    """Per-cycle tables (Markdown, the paper's Table I form) of one or more runs, their wall time per
    phase and step latencies, and their spread across runs (seeds)."""
    from stlctl.loop.report import cycle_rows, phase_line, spread_markdown, table_markdown

    with _loop_errors():
        from stlctl.runs import RunDir

        opened = [RunDir.open(r) for r in runs]
        rows = {str(r.path): cycle_rows(r) for r in opened}
    for path, rs in rows.items():
        cfg = RunDir(Path(path)).config()
        seed = (cfg.get("train") or {}).get("seed", "?")
        out.print(f"\n{path} (seed {seed})", markup=False, soft_wrap=True)
        out.print(table_markdown(rs), markup=False, soft_wrap=True)
        out.print(phase_line(RunDir(Path(path))), markup=False, soft_wrap=True)
    if len(rows) > 1:
        out.print("\nacross runs: mean (min-max)", markup=False, soft_wrap=True)
        out.print(spread_markdown(list(rows.values())), markup=False, soft_wrap=True)
