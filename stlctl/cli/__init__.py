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


def _reflow(doc: str) -> str:
    """One line per paragraph. The docstrings wrap at 100 columns; typer keeps those line breaks
    (its first line alone is the command's title), so the help showed lines cut mid-sentence."""
    paragraphs = re.split(r"\n\s*\n", doc.strip())
    return "\n\n".join(" ".join(line.strip() for line in para.splitlines()) for para in paragraphs)


def _terminal_help(typer_app: typer.Typer) -> None:
    """A command's help is its docstring, written in reST for the API pages; on a terminal ````x````
    reads as 'x' and each paragraph is one reflowed line. Set once, here, so the docstrings stay
    what the API docs render."""
    for info in typer_app.registered_commands:
        if info.help is None and info.callback is not None and info.callback.__doc__:
            text = re.sub(r"``(.+?)``", r"'\1'", inspect.getdoc(info.callback) or "", flags=re.S)
            info.help = _reflow(text)
    for group in typer_app.registered_groups:
        if group.typer_instance is not None:
            _terminal_help(group.typer_instance)


_terminal_help(app)
