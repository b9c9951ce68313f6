"""``stlctl sweep SPEC... --robot R [--seeds 0-9] [--grid key=v1,v2 ...] [--out DIR]``: many runs on Ray."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stlctl.cli.app import PresetOpt, RobotOpt, SetOpt, app, boundary, err, out


def _row(name: str, res: dict) -> str:
    if res.get("status") == "failed":
        return f"  {name}: FAILED after {res.get('seconds', 0):.0f} s: {res.get('error')}"
    last = res.get("last") or {}
    how = "already done" if res.get("skipped") else ("resumed, done" if res.get("resumed") else "done")
    succ = last.get("cbf_success")
    tail = f"; cycle {last.get('cycle')} success with filter {100 * succ:.0f}%" if succ is not None else ""
    took = "" if res.get("skipped") else f" in {res.get('seconds', 0):.0f} s (peak RSS {res.get('peak_rss_mb')} MiB)"
    return f"  {name}: {how}{took}{tail}"


@app.command("sweep")
def sweep_cmd(
    specs: Annotated[list[str], typer.Argument(help="Spec files or packaged spec names.")],
    robot: RobotOpt = None,
    seeds: Annotated[str, typer.Option(help="Seeds, e.g. 0-9 or 0,3,5-7.")] = "0",
    grid: Annotated[list[str] | None, typer.Option("--grid", help="A setting and its values, e.g. --grid "
                                                   "improve.lr=1e-3,5e-3 (repeat for a product of grids).")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", "-o", help="Sweep folder: one run directory per trial "
                                                 "(default sweeps/<robot>_<specs>). Re-run the same command "
                                                 "to resume.")] = None,
    address: Annotated[str | None, typer.Option(help="An existing Ray cluster: auto, HOST:6379 or "
                                                "ray://HOST:10001 (default: $RAY_ADDRESS, else a local Ray started "
                                                "for the sweep).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, help="Trials at once on the local Ray or local processes "
                                                "(default: one per core).")] = None,
    backend: Annotated[str, typer.Option(help="ray, or local (processes on this machine, no Ray).")] = "ray",
    cycles: Annotated[int | None, typer.Option(help="Cycles of every trial.")] = None,
    sets: SetOpt = None,
    preset: PresetOpt = None,
) -> None:
    """Train every combination of SPECs, --grid points and --seeds, each as an ordinary run directory
    under --out, on Ray. Finished trials are skipped and interrupted ones resumed when the same command
    runs again; a failed trial is reported and the others go on (exit 1 if any failed). Aggregate with
    ``stlctl report DIR``."""
    with boundary():
        from stlctl.api.sweep import check_points, plan_sweep, run_sweep
        from stlctl.cli.train_cmds import _overrides
        from stlctl.runlock import safe_name
        from stlctl.settings import SettingsError

        if robot is None:
            raise SettingsError("--robot is required")
        trials, robot_path = plan_sweep(list(specs), robot, seeds, grid)
        base = _overrides(sets, preset, cycles=cycles)
        for point, why in check_points(trials, robot_path, base).items():  # said now, not only per trial
            err.print(f"warning: --grid point {point}: {why}; its trials will fail", markup=False, soft_wrap=True)
        folder = out_dir or Path("sweeps") / safe_name("_".join([Path(robot).stem, *(Path(s).stem for s in specs)]))
        where = address or ("local processes" if backend == "local" else "a local Ray")
        out.print(f"sweep {folder}: {len(trials)} trials on {where}", markup=False)
        results = run_sweep(folder, trials, robot_path, base, backend=backend, address=address, workers=workers,
                            on_result=lambda t, r: out.print(_row(t.name, r), markup=False, soft_wrap=True))
        failed = sorted(n for n, r in results.items() if r.get("status") == "failed")
        out.print(f"{len(results) - len(failed)} of {len(results)} trials done; aggregate with: "
                  f"stlctl report {folder}", markup=False)
    if failed:
        err.print(f"{len(failed)} trial(s) failed: {', '.join(failed)}", markup=False, soft_wrap=True)
        raise typer.Exit(1)
