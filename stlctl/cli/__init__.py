"""The ``stlctl`` command line (console script ``stlctl.cli:app``).

Thin by design: each command parses its options, calls one function of :mod:`stlctl.api`, and
prints the result with rich; :func:`stlctl.cli.app.boundary` decides how failures look. The
command modules import the library lazily, inside the commands, so ``stlctl --help`` stays fast.
"""

from stlctl.cli import export_cmd, resources_cmd, spec_cmds, sweep_cmd, train_cmds  # noqa: F401 - registers commands
from stlctl.cli.app import app

__all__ = ["app"]
