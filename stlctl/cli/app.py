"""The ``stlctl`` Typer application, its consoles, shared options, and the error boundary.

The boundary (:func:`boundary`) is the one place that decides how a failure looks: a
:class:`~stlctl.errors.UserError` is something the user can fix and prints as one message (exit
1); Ctrl-C says how to continue (exit 130); anything else is a bug in stlctl and prints its
traceback and where to report it (exit 70, ``EX_SOFTWARE``).
"""

from __future__ import annotations

import errno
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console

from stlctl import __version__
from stlctl.errors import UserError

ISSUES_URL = "https://github.com/stlctl/stlctl/issues"
BUG_EXIT = 70  # EX_SOFTWARE (sysexits.h): an internal error
DISK_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}  # the disk, not stlctl: a one-line message
ACCESS_ERRORS = {errno.EACCES, errno.EPERM}  # a file or folder the user may not write (a read-only run directory)

app = typer.Typer(
    name="stlctl",
    help="Learn safe robot controllers from Signal Temporal Logic specifications.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)
robots_app = typer.Typer(help="List robot descriptors, or render a robot's scene.", add_completion=False)
app.add_typer(robots_app, name="robots")

out = Console(highlight=False)
err = Console(stderr=True, highlight=False, soft_wrap=True)

RobotOpt = Annotated[str | None, typer.Option("--robot", "-r", help="Robot name in robots/ or a path to a "
                                              "descriptor .yaml; gives the signals and dt.")]
DtOpt = Annotated[float | None, typer.Option("--dt", help="Control period in seconds (overrides the robot's); "
                                             "needed for intervals written in seconds.")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="Override a setting, e.g. --set improve.n_rollouts=100 "
                                                  "(stlctl settings lists every key).")]
PresetOpt = Annotated[str | None, typer.Option("--preset", help="A named bundle of settings, applied before "
                                               "--set: lean (fewer initial runs, see docs/results.md), or a "
                                               "path to a preset .yaml.")]


def _print_version(value: bool) -> None:
    if value:
        out.print(f"stlctl {__version__}")
        raise typer.Exit(0)


# Commands that never need torch: importing it would cost ~1.7 s of their start (fast start).
NO_TORCH = frozenset({"check", "monitor", "robots", "settings", "specs"})


@app.callback()
def _main(ctx: typer.Context,
          version: Annotated[bool, typer.Option("--version", help="Print the version and exit.", is_eager=True,
                                                callback=_print_version)] = False) -> None:
    if ctx.invoked_subcommand in NO_TORCH:
        return
    import torch

    # Small networks: one thread is as fast as two on a quiet 2-core machine and far faster
    # on a busy one (measured, see docs/benchmarks/).
    torch.set_num_threads(1)


def user_message(exc: UserError) -> str:
    """The one-screen text of a user error (a spec error shows its line and caret)."""
    render = getattr(exc, "render", None)
    if callable(render):
        return str(render())
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return f"error: {text}"


def issues_url() -> str:
    try:
        import importlib.metadata as md

        for entry in md.metadata("stlctl").get_all("Project-URL") or []:
            label, _, url = entry.partition(",")
            if label.strip().lower() == "issues":
                return url.strip()
    except Exception:  # noqa: BLE001 - the report line must never fail
        pass
    return ISSUES_URL


@contextmanager
def boundary(resume: Path | None = None) -> Iterator[None]:
    """Run a command's body: user errors as one message, anything else as a reported bug.

    ``resume``: the run directory an interrupted command can be continued on."""
    from stlctl.runlock import release_all

    try:
        yield
    except (typer.Exit, typer.Abort, typer.TyperException):  # the command line's own exits and usage errors
        raise
    except UserError as exc:
        err.print(user_message(exc), markup=False)
        raise typer.Exit(1) from None
    except OSError as exc:
        if exc.errno not in DISK_ERRORS | ACCESS_ERRORS:
            _bug()
        where = f" {exc.filename}:" if exc.filename else ""
        again = f"then --resume: stlctl train --resume {resume}" if resume else "then run the command again"
        fix = "fix its permissions (or run as its owner)" if exc.errno in ACCESS_ERRORS else \
            "free space (or make the disk writable)"
        err.print(f"error:{where} {exc.strerror or exc}; finished steps are saved: {fix}, {again}", markup=False)
        raise typer.Exit(1) from None
    except (MemoryError, RuntimeError) as exc:
        if not _out_of_memory(exc):
            _bug()
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        err.print(f"error: out of memory ({first[:160]}): the settings ask for more than this machine has; "
                  "lower the sizes (policy.width, policy.layers, model.hidden, improve.n_rollouts, "
                  "eval_workers) in a new run (or --force)", markup=False)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        where = f" with: stlctl train --resume {resume}" if resume else " by running the same command again"
        err.print(f"\ninterrupted; finished steps are saved, continue{where}", markup=False)
        raise typer.Exit(130) from None
    except Exception:
        _bug()
    finally:
        release_all()  # run-directory locks end with the command, also when it runs in-process


def _out_of_memory(exc: BaseException) -> bool:
    """A failed allocation (Python's MemoryError, torch's CPU allocator, CUDA out of memory): the
    settings asked for more than the machine has, which is not a bug."""
    text = str(exc)
    return isinstance(exc, MemoryError) or "can't allocate memory" in text or "out of memory" in text.lower()


def _bug() -> NoReturn:
    """Inside an ``except``: the traceback, where to report it, exit 70."""
    err.print(traceback.format_exc().rstrip(), markup=False)
    err.print(f"This is a bug in stlctl {__version__}, not a problem with your input; please report it "
              f"(with the lines above) at {issues_url()}", markup=False)
    raise typer.Exit(BUG_EXIT) from None
