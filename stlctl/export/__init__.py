"""``stlctl export``: a trained controller as a directory that runs without torch or stlctl.

``export_run(run_dir, out, cycle=None)`` writes ``out/`` with ``controller.npz`` (policy, model
and filter data), ``controller.json`` (sizes, names, settings, provenance), ``stlctl_controller.py``
(the runtime: ``Controller.load(out)``, ``reset()``, ``act(x)``, ``act(x, filter=False)``,
``last_info``), and ``_qp.py`` / ``_polish.py`` (the filter's program). Only numpy and clarabel
are needed to run it. See :mod:`stlctl.export.writer` for the format and why.
"""

from __future__ import annotations

from pathlib import Path

from stlctl.export.writer import RUNTIME, ExportError, export_controller

__all__ = ["export_run", "export_controller", "ExportError", "RUNTIME"]


def export_run(run_dir: str | Path, out: str | Path, cycle: int | None = None) -> Path:
    """Export cycle ``cycle`` (default: the last) of the run at ``run_dir`` to ``out``."""
    from stlctl import __version__
    from stlctl.api.controller import Controller

    ctrl = Controller.load(run_dir, cycle)
    return export_controller(ctrl, out, {"run": str(Path(run_dir).resolve()), "stlctl": __version__})
