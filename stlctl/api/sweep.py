"""Run a sweep's trials on Ray (or local processes): each trial is ``stlctl train`` on its own run directory.

The plan and the manifest are :mod:`stlctl.loop.sweep`'s; this module runs them. Each trial runs
in a worker process that serves that one trial only (Ray ``max_calls=1``; local processes with
``max_tasks_per_child=1``): the run-directory lock, torch's state and the memory go with the
process. A trial calls the same functions as ``stlctl train`` (:func:`stlctl.api.training.new_run`
and :func:`~stlctl.api.training.train`, or :func:`stlctl.api.resume.resume_run` for a run
directory with steps left), so a sweep's run directory is an ordinary one. A failing trial is
recorded (``status: failed`` and the one-line reason in the manifest) and the others go on.

Ray: ``address=None`` starts a local Ray for the sweep (``workers`` CPUs, one trial per CPU) and
stops it afterwards (unless ``RAY_ADDRESS`` names a cluster); ``"auto"``, ``"HOST:6379"`` or
``"ray://host:10001"`` joins an existing cluster (every node
needs stlctl installed and the output folder on a shared file system: docs/scale.md).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stlctl.errors import UserError
from stlctl.loop.sweep import (
    SweepError,
    Trial,
    open_manifest,
    parse_grid,
    parse_seeds,
    plan_trials,
    save_manifest,
    trial_state,
)
from stlctl.loop.sweep_report import is_sweep, sweep_report

__all__ = ["RayMissingError", "SweepError", "Trial", "check_points", "is_sweep", "plan_sweep", "run_sweep",
           "run_trial", "sweep_report"]

Result = dict[str, Any]


class RayMissingError(UserError):
    """``--backend ray`` without Ray installed."""


def plan_sweep(specs: list[str | Path], robot: str | Path, seeds: str = "0",
               grid: list[str] | None = None) -> tuple[list[Trial], str]:
    """The trials, with each spec and the robot as an absolute path (workers may run elsewhere, in
    another directory); every spec is parsed and checked against the robot first."""
    from stlctl.resources import find_spec
    from stlctl.robots.descriptor import load_robot
    from stlctl.spec import load_spec

    rob = load_robot(robot)
    paths = []
    for s in specs:
        path = Path(find_spec(s) or Path(s)).resolve()
        load_spec(path, rob)  # a bad spec is one message now, not one failed trial per grid point
        paths.append(str(path))
    return plan_trials(paths, parse_seeds(seeds), parse_grid(grid or [])), str(Path(rob.path).resolve())


def check_points(trials: list[Trial], robot: str | Path, base: dict[str, Any] | None = None) -> dict[str, str]:
    """``{grid point: why its settings are refused}`` for every point (``base``, the shared ``--set``
    overrides, with the point's values) that no trial could run with; empty when all can. A sweep
    where *no* point can run raises the first point's error instead: nothing would train. Points
    that cannot run among others that can are left to fail as their trials, reported like any other
    failure, so the rest of the sweep still runs."""
    from stlctl.api.training import run_settings
    from stlctl.robots.descriptor import load_robot
    from stlctl.settings import SettingsError

    rob = load_robot(robot)
    refused: dict[str, str] = {}
    points = {t.point(): t for t in trials}
    for point, trial in points.items():
        try:
            run_settings(rob, trial.overrides(base or {}))
        except SettingsError as exc:
            refused[point] = str(exc)
    if points and len(refused) == len(points):
        point, why = next(iter(refused.items()))
        raise SettingsError(f"--grid point {point}: {why}" if point != "-" else why)
    return refused


def _last_eval(run_dir: Path) -> dict[str, Any] | None:
    from stlctl.loop.report import cycle_rows
    from stlctl.runs import RunDir

    rows = cycle_rows(RunDir.open(run_dir))
    if not rows:
        return None
    last = rows[-1]
    return {"cycle": last.cycle, **{f"{mode}_success": m.success_rate for mode, m in last.modes.items()},
            **{f"{mode}_unsafe": m.unsafe_rate for mode, m in last.modes.items()}}


def run_trial(out: str, trial: Trial, robot: str, base: dict[str, Any]) -> Result:
    """One trial in this process: new, resumed, or skipped when finished. Never raises: a failure is
    the result ``{"status": "failed", "error": ...}`` (a user error's message, else the last
    traceback line; the whole traceback in ``RUN/sweep_error.txt``)."""
    import resource

    import torch

    torch.set_num_threads(1)  # one trial per core
    run_dir = Path(out) / trial.name
    t0 = time.perf_counter()
    res: Result = {"host": os.uname().nodename, "pid": os.getpid()}
    try:
        state = trial_state(run_dir)
        if state == "done":
            return {**res, "status": "done", "skipped": True, "last": _last_eval(run_dir)}
        from stlctl.api import training

        if state == "partial":
            from stlctl.api.resume import resume_run
            from stlctl.runlock import hold

            hold(run_dir)
            ctx = resume_run(run_dir)
        else:
            ctx = training.new_run(Path(trial.spec), robot, run_dir, trial.overrides(base))
        if "eval_overlap" not in base:  # one trial = one core: no second process beside the training
            ctx = dataclasses.replace(ctx, cfg=dataclasses.replace(ctx.cfg, eval_overlap=False))
        training.train(ctx)
        res.update(status="done", resumed=state == "partial", last=_last_eval(run_dir))
    except UserError as exc:
        res.update(status="failed", error=str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    except Exception as exc:  # noqa: BLE001 - a bug in one trial must not stop the sweep: reported with its trace
        res.update(status="failed", error=f"{type(exc).__name__}: {exc}".splitlines()[0])
        if run_dir.is_dir():
            (run_dir / "sweep_error.txt").write_text(traceback.format_exc())
    res["seconds"] = round(time.perf_counter() - t0, 2)
    res["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)  # Linux: KiB
    return res


def _on_ray(jobs: list[tuple[str, Trial, str, dict[str, Any]]], address: str | None, workers: int | None,
            done: Callable[[Trial, Result], None]) -> None:
    try:
        import ray
    except ImportError:
        raise RayMissingError("stlctl sweep runs on Ray, which is not installed: pip install 'stlctl[ray]' "
                              "(or use --backend local)") from None
    started = False
    address = address or os.environ.get("RAY_ADDRESS") or None  # Ray's own convention for "that cluster"
    if not ray.is_initialized():
        opts: dict[str, Any] = {"address": address, "log_to_driver": False, "logging_level": logging.WARNING}
        if address is None:  # a local Ray for this sweep: small object store (trials return small dicts)
            opts.update(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                        object_store_memory=100 * 2**20)
        try:
            ray.init(**opts)
        except Exception as exc:  # noqa: BLE001 - a wrong address or a cluster that is down: the user's to fix
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise SweepError(f"cannot start or reach {where}: {type(exc).__name__}: {exc}".splitlines()[0]) from None
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(run_trial)
        refs = {remote.remote(*job): job[1] for job in jobs}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            trial = refs.pop(ready[0])
            try:
                res = ray.get(ready[0])
            except Exception as exc:  # noqa: BLE001 - the worker died (memory, signal): that trial failed
                res = {"status": "failed", "error": f"worker lost: {type(exc).__name__}: {exc}".splitlines()[0]}
            done(trial, res)
    finally:
        if started:
            ray.shutdown()


def _on_processes(jobs: list[tuple[str, Trial, str, dict[str, Any]]], workers: int | None,
                  done: Callable[[Trial, Result], None]) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    n = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"), max_tasks_per_child=1) as ex:
        futures = {ex.submit(run_trial, *job): job[1] for job in jobs}
        for fut in as_completed(futures):
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker that died
                res = {"status": "failed", "error": f"worker lost: {type(exc).__name__}: {exc}".splitlines()[0]}
            done(futures[fut], res)


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out} is a file: give a folder for the sweep")
    parent = next((p for p in out.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise SweepError(f"cannot create the sweep folder {out}: {parent} is a file, not a folder")


def run_sweep(out: Path, trials: list[Trial], robot: str, base: dict[str, Any] | None = None, *,
              backend: str = "ray", address: str | None = None, workers: int | None = None,
              on_result: Callable[[Trial, Result], None] | None = None) -> dict[str, Result]:
    """Run (or skip, or resume) every trial under ``out``; the manifest is rewritten after each one.
    ``base`` (nested like ``--set``) applies to every trial, with ``eval_workers: 1`` by default
    (and no background evaluation unless ``base`` sets ``eval_overlap``: one process per trial).
    Returns ``{trial name: result}``; failed trials have ``status == "failed"`` and an ``error``."""
    if backend not in ("ray", "local"):
        raise SweepError(f"--backend {backend!r}: expected ray or local")
    if backend == "local" and address is not None:
        raise SweepError("--address needs --backend ray")
    out = Path(out).resolve()
    # one trial = one core: evaluation in the trial's own process unless the settings say otherwise
    # (its numbers do not depend on the worker count)
    base = {"eval_workers": 1, **(base or {})}
    _check_out(out)
    doc = open_manifest(out, robot, base, trials)
    try:
        save_manifest(out, doc)
    except OSError as exc:  # /proc, a read-only or full disk: before any trial starts
        raise SweepError(f"cannot create the sweep folder {out}: {exc.strerror or exc}") from None
    results: dict[str, Result] = {}

    def done(trial: Trial, res: Result) -> None:
        results[trial.name] = res
        entry = doc["trials"][trial.name]
        entry.pop("error", None)  # a retried trial that now succeeds keeps no stale reason
        entry.update({k: v for k, v in res.items() if k != "skipped"})
        save_manifest(out, doc)
        if on_result is not None:
            on_result(trial, res)

    jobs = []
    for t in trials:  # finished trials are not sent anywhere
        if trial_state(out / t.name) == "done":
            done(t, {"status": "done", "skipped": True, "last": _last_eval(out / t.name)})
        else:
            jobs.append((str(out), t, robot, base))
    if not jobs:
        return results
    if backend == "ray":
        _on_ray(jobs, address, workers, done)
    else:
        _on_processes(jobs, workers, done)
    return results
