"""The ``stlctl`` command line. Thin: parse options, call library functions, print with rich."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated, TypeVar

import typer
from rich.console import Console
from rich.table import Table
from rich.tree import Tree

from stlctl import __version__

app = typer.Typer(
    name="stlctl",
    help="Learn safe robot controllers from Signal Temporal Logic specifications.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    pretty_exceptions_enable=False,
)
robots_app = typer.Typer(help="List robot descriptors, or render a robot's scene.", add_completion=False)
app.add_typer(robots_app, name="robots")

out = Console(highlight=False)
err = Console(stderr=True, highlight=False, soft_wrap=True)
T = TypeVar("T")


class Semantics(StrEnum):
    classical = "classical"
    sound = "sound"
    lse = "lse"


RobotOpt = Annotated[str | None, typer.Option("--robot", "-r", help="Robot name in robots/ or a path to a "
                                              "descriptor .yaml; gives the signals and dt.")]
DtOpt = Annotated[float | None, typer.Option("--dt", help="Control period in seconds (overrides the robot's); "
                                             "needed for intervals written in seconds.")]


def _print_version(value: bool) -> None:
    if value:
        out.print(f"stlctl {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(version: Annotated[bool, typer.Option("--version", help="Print the version and exit.", is_eager=True,
                                                callback=_print_version)] = False) -> None:
    import torch

    # Small networks: one thread is as fast as two on a quiet 2-core machine and far faster
    # on a busy one (measured: 25-45x faster when another process holds a core).
    torch.set_num_threads(1)


@contextmanager
def _user_errors() -> Iterator[None]:
    """Print bad-input errors as one clean message (never a traceback) and exit 1."""
    from stlctl.robots.descriptor import DescriptorError
    from stlctl.spec.errors import SpecError
    from stlctl.spec.robustness import HorizonError, MissingSignalError
    from stlctl.traces import TraceError

    try:
        yield
    except SpecError as exc:
        err.print(exc.render(), markup=False)
        raise typer.Exit(1) from None
    except (DescriptorError, TraceError, HorizonError, MissingSignalError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        err.print(f"error: {msg}", markup=False)
        raise typer.Exit(1) from None


def _robot(name: str | None):  # noqa: ANN202 - RobotSpec | None, imported lazily
    if name is None:
        return None
    from stlctl.robots.descriptor import load_robot

    return load_robot(name)


def _run(fn: Callable[[], T]) -> T:
    with _user_errors():
        return fn()


@app.command()
def check(
    spec: Annotated[Path, typer.Argument(help="The .stl file.")],
    robot: RobotOpt = None,
    dt: DtOpt = None,
    steps: Annotated[int | None, typer.Option(help="Steps in a run; an error if the horizon is longer.")] = None,
) -> None:
    """Parse and check a spec: the formula tree, its horizon, the signals it reads, and each safety
    conjunct with its CBF class (affine / concave quadratic / convex quadratic)."""
    from stlctl.spec import load_spec
    from stlctl.spec.parse import fmt_dt
    from stlctl.spec.pretty import tree_lines

    with _user_errors():
        rob = _robot(robot)
        s = load_spec(spec, rob, dt, steps)
    eff_dt = s.dt
    tree = Tree(f"[bold]{spec}[/bold]" + (f"  (robot {rob.name})" if rob else ""))
    stack = [tree]
    for depth, label in tree_lines(s.formula, eff_dt):
        del stack[depth + 1:]
        stack.append(stack[depth].add(label, highlight=False))
    out.print(tree)
    hrz = s.horizon
    secs = f" = {hrz * eff_dt:.4g} s at dt = {fmt_dt(eff_dt)} s" if eff_dt else ""
    out.print(f"horizon: [bold]{hrz}[/bold] steps{secs}; a run needs {hrz + 1} samples")
    used = sorted(s.signals)
    if rob is not None:
        dims = rob.signal_dims()
        out.print("signals: " + ", ".join(f"{n} ({dims[n]})" if dims[n] > 1 else n for n in used))
    else:
        out.print("signals: " + (", ".join(used) or "none") + "  (no robot: free names are scalar signals)")
    if s.barriers:
        table = Table(title="safety conjuncts (CBF rows)", title_justify="left")
        for col in ("#", "steps", "barrier", "class", "variables"):
            table.add_column(col)
        for i, b in enumerate(s.barriers, 1):
            variables = ", ".join(f"{n}[{k}]" for n, k in b.variables)
            table.add_row(str(i), f"[{b.a}, {b.b}]", b.label, b.kind, variables)
        out.print(table)
    else:
        out.print("safety: none (no safety filter rows)")


@app.command()
def monitor(
    spec: Annotated[Path, typer.Argument(help="The .stl file.")],
    traces: Annotated[list[Path], typer.Argument(help="CSV files: a header row, one row per step.")],
    robot: RobotOpt = None,
    dt: DtOpt = None,
    semantics: Annotated[Semantics, typer.Option(help="classical (min/max), sound (Varnai-Dimarogonas), "
                                                 "lse (logsumexp).")] = Semantics.classical,
    strict_until: Annotated[bool, typer.Option("--strict-until", help="Strict Until (rtamt's discrete "
                                               "semantics) instead of non-strict.")] = False,
    nu: Annotated[float, typer.Option(help="Sharpness of the sound semantics.")] = 5.0,
    temperature: Annotated[float, typer.Option(help="Temperature of the lse semantics.")] = 10.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list instead of a table.")] = False,
) -> None:
    """Robustness of recorded traces. Without a robot, each CSV column is a scalar signal named by its
    header (``p.x, p.y`` or ``p[0], p[1]`` form a vector ``p``); with a robot, the columns are its states."""
    from stlctl.monitor import monitor_traces

    with _user_errors():
        rob = _robot(robot)
        results = monitor_traces(spec, traces, rob, dt, semantics.value, strict_until, nu, temperature)
    if as_json:
        sys.stdout.write(json.dumps([{"trace": str(r.path), "robustness": r.robustness,
                                      "satisfied": r.satisfied} for r in results], indent=2) + "\n")
        return
    table = Table(title=f"{spec}  ({semantics.value} robustness)", title_justify="left")
    for col, just in (("trace", "left"), ("samples", "right"), ("robustness", "right"), ("satisfied", "center")):
        table.add_column(col, justify=just)  # type: ignore[arg-type]
    for r in results:
        mark = "[green]yes[/green]" if r.satisfied else "[red]no[/red]"
        table.add_row(str(r.path), str(r.samples), f"{r.robustness:+.6g}", mark)
    out.print(table)
    n_ok = sum(r.satisfied for r in results)
    out.print(f"{n_ok} of {len(results)} traces satisfy the spec")


@robots_app.callback(invoke_without_command=True)
def robots_list(ctx: typer.Context) -> None:
    """List the robot descriptors in robots/, one line each."""
    if ctx.invoked_subcommand is not None:
        return
    from stlctl.robots.descriptor import DescriptorError, list_descriptors, load_robot

    table = Table(title="robots", title_justify="left")
    for col in ("name", "system", "dt [s]", "states", "controls", "signals", "description"):
        table.add_column(col)
    for path in list_descriptors():
        try:
            r = load_robot(path)
        except DescriptorError as exc:
            table.add_row(path.stem, "[red]invalid[/red]", "", "", "", "", str(exc))
            continue
        sigs = ", ".join(f"{n}({s.dim})" if s.dim > 1 else n for n, s in r.signals.items())
        summary = r.description.split(". ")[0].rstrip(".")  # one line per robot: the first sentence
        table.add_row(r.name, r.system, f"{r.dt:.4g}", str(r.n_state), str(r.n_control), sigs, summary)
    out.print(table)


@robots_app.command("show")
def robots_show(
    name: Annotated[str, typer.Argument(help="Robot name or descriptor path.")],
    out_path: Annotated[Path, typer.Option("--out", "-o", help="PNG file to write.")] = Path("scene.png"),
    spec: Annotated[Path | None, typer.Option(help="Draw this spec's regions in the scene.")] = None,
    width: Annotated[int, typer.Option(help="Image width in pixels.")] = 960,
    height: Annotated[int, typer.Option(help="Image height in pixels.")] = 720,
) -> None:
    """Render a robot's scene (PyBullet TinyRenderer) to a PNG, with a spec's regions drawn."""
    import numpy as np

    from stlctl.spec import load_spec

    with _user_errors():
        rob = _robot(name)
        regions = list(load_spec(spec, rob).all_regions().values()) if spec else []
    system = rob.make_system()
    try:
        x0 = system.sample_initial_state(np.random.default_rng(0))
        system.reset(x0)
        path = system.render(out_path, regions, width, height)
    except NotImplementedError as exc:
        err.print(f"error: {exc}", markup=False)
        raise typer.Exit(1) from None
    finally:
        system.close()
    out.print(f"wrote {path}")


# The learning-loop commands live in their own module; importing it registers them on `app`.
from stlctl import cli_train  # noqa: E402, F401
