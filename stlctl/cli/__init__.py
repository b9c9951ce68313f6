"""The ``stlctl`` command line (console script ``stlctl.cli:app``).

Thin by design: each command parses its options, calls one function of :mod:`stlctl.api`, and
prints the result with rich; :func:`stlctl.cli.app.boundary` decides how failures look. The
command modules import the library lazily, inside the commands, so ``stlctl --help`` stays fast.
"""

import inspect
import re

import typer

from stlctl.cli import export_cmd, resources_cmd, spec_cmds, sweep_cmd, train_cmds  # noqa: F401 - registers commands
from stlctl.cli.app import app

__all__ = ["app"]


def _terminal_help(typer_app: typer.Typer) -> None:
    """A command's help is its docstring, written in reST for the API pages; on a terminal ````x````
    reads as 'x'. Set once, here, so the docstrings stay what the API docs render."""
    for info in typer_app.registered_commands:
        if info.help is None and info.callback is not None and info.callback.__doc__:
            info.help = re.sub(r"``(.+?)``", r"'\1'", inspect.getdoc(info.callback) or "", flags=re.S)
    for group in typer_app.registered_groups:
        if group.typer_instance is not None:
            _terminal_help(group.typer_instance)


_terminal_help(app)
