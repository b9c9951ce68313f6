"""``stlctl export RUN [--cycle K] --out DIR``: a trained controller that runs without torch."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stlctl.cli.app import app, boundary, out


@app.command("export")
def export_cmd(
    run_dir: Annotated[Path, typer.Argument(help="Run directory.")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Directory to write (new, empty, or an earlier "
                                          "export).")],
    cycle: Annotated[int | None, typer.Option(help="Cycle whose policy and filter to export (default: the "
                                              "last trained).")] = None,
) -> None:
    """Write a cycle's policy, model and safety filter as a self-contained controller: numpy + clarabel
    code and data (no torch, no pybullet, no stlctl). Use: ``sys.path.insert(0, DIR); from
    stlctl_controller import Controller; c = Controller.load(DIR); c.reset(); u = c.act(x)``."""
    with boundary():
        from stlctl.export import RUNTIME, export_run

        path = export_run(run_dir, out_dir, cycle)
        out.print(f"wrote {path}/ ({RUNTIME}, controller.npz, controller.json, _qp.py, _polish.py, _fk.py); "
                  "needs numpy and clarabel only", soft_wrap=True, markup=False)
