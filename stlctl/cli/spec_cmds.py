"""``stlctl check / monitor / robots``: specs, recorded traces and robot descriptors."""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table
from rich.tree import Tree

from stlctl.cli.app import DtOpt, RobotOpt, app, boundary, err, out, robots_app


class Semantics(StrEnum):
    classical = "classical"
    sound = "sound"
    lse = "lse"


@app.command()
def check(
    spec: Annotated[Path, typer.Argument(help="The .stl file, or a spec's name (stlctl specs lists them).")],
    robot: RobotOpt = None,
    dt: DtOpt = None,
    steps: Annotated[int | None, typer.Option(min=1, help="Steps in a run; an error if the horizon is longer "
                                                   "(default: the robot's run_steps).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of the tree and tables.")] = False,
) -> None:
    """Parse and check a spec: the formula tree, its horizon, the signals it reads, and each safety
    conjunct with its CBF class (affine / concave quadratic / convex quadratic). With a robot, also
    warn about conjuncts already false at t = 0 from some of 1000 sampled initial states."""
    with boundary():
        from stlctl.api.specs import check_spec

        c = check_spec(spec, robot, dt, steps)
        s, rob = c.spec, c.robot
        starts = _start_warnings(c)
        notes = _descriptor_warnings(rob)
        if as_json:
            from stlctl.api.jsonout import dumps
            from stlctl.api.scripting import check_doc

            sys.stdout.write(dumps(check_doc(c, starts, notes), indent=2) + "\n")
            return
        tree = Tree(f"[bold]{escape(str(spec))}[/bold]" + (f"  (robot {escape(rob.name)})" if rob else ""))
        stack = [tree]
        for depth, label in c.tree:
            del stack[depth + 1:]
            stack.append(stack[depth].add(escape(label), highlight=False))  # `[p.x, p.y]` is no markup
        out.print(tree)
        hrz = s.horizon
        secs = f" = {hrz * s.dt:.4g} s at dt = {c.dt_text} s" if s.dt else ""
        out.print(f"horizon: [bold]{hrz}[/bold] steps{secs}; a run needs {hrz + 1} samples")
        used = sorted(s.signals)
        dims = c.signal_dims
        if dims is not None:
            out.print("signals: " + (", ".join(f"{n} ({dims[n]})" if dims[n] > 1 else n for n in used) or "none"))
        else:
            out.print("signals: " + (", ".join(used) or "none") + "  (no robot: free names are scalar signals)")
        if s.barriers:
            table = Table(title="safety conjuncts (CBF rows)", title_justify="left")
            for col in ("#", "steps", "barrier", "class", "variables"):
                table.add_column(col)
            for i, b in enumerate(s.barriers, 1):
                variables = ", ".join(f"{n}[{k}]" for n, k in b.variables)
                table.add_row(str(i), f"[{b.a}, {b.b}]", escape(b.label), b.kind, escape(variables))
            out.print(table)
        elif c.filter_note:
            err.print("note: this safety part cannot give safety-filter rows (train and check --robot refuse it; "
                      f"monitor is fine):\n{c.filter_note}", markup=False)
        else:
            out.print("safety: none (no safety filter rows)")
        for v in starts:
            err.print(f"warning: {v.message()}", markup=False)
        for note in notes:
            err.print(f"warning: {note}", markup=False)


def _start_warnings(c: Any) -> list[Any]:
    """With a robot: conjuncts false at t = 0 from some of 1000 initial states (stlctl/api/authoring.py)."""
    if c.robot is None:
        return []
    from stlctl.api.authoring import start_violations

    return start_violations(c.spec, c.robot, 1000)


def _descriptor_warnings(robot: Any) -> list[str]:
    """The descriptor's own problems that do not stop a run (a urdf arm's joint damping too stiff for
    its physics substep: stlctl/robots/urdf_stability.py); each text starts with the descriptor's path."""
    if robot is None:
        return []
    from stlctl.robots.urdf_stability import damping_warnings

    return damping_warnings(robot)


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
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list instead of a table (strict JSON: "
                                          "a non-finite robustness is null).")] = False,
    fail_on_violation: Annotated[bool, typer.Option("--fail-on-violation", help="Exit with status 3 when some "
                                                    "trace does not satisfy the spec.")] = False,
) -> None:
    """Robustness of recorded traces. Without a robot, each CSV column is a scalar signal named by its
    header (``p.x, p.y`` or ``p[0], p[1]`` form a vector ``p``); with a robot, the columns are its states.

    Exit status: 0 ok, 1 bad input, 2 usage, 3 a violation (with --fail-on-violation)."""
    with boundary():
        results = _monitor(spec, traces, robot, dt, semantics.value, strict_until, nu, temperature)
        if as_json:
            from stlctl.api.jsonout import dumps
            from stlctl.api.scripting import monitor_doc

            sys.stdout.write(dumps(monitor_doc(results), indent=2) + "\n")
        else:
            _monitor_table(spec, semantics.value, results)
    if fail_on_violation and not all(r.satisfied for r in results):
        from stlctl.api.scripting import EXIT_VIOLATION

        raise typer.Exit(EXIT_VIOLATION)


def _monitor(spec: Path, traces: list[Path], robot: str | None, dt: float | None, semantics: str,
             strict_until: bool, nu: float, temperature: float) -> list[Any]:
    """The numpy path (no torch import) for classical robustness without a robot, else the engine."""
    if robot is None and semantics == "classical":
        from stlctl.api.scripting import fast_monitor
        from stlctl.resources import find_spec

        return fast_monitor(find_spec(spec) or spec, traces, dt, strict_until)
    from stlctl.api.specs import monitor as monitor_traces

    return monitor_traces(spec, traces, robot, dt, semantics, strict_until, nu, temperature)


def _monitor_table(spec: Path, semantics: str, results: list[Any]) -> None:
    table = Table(title=f"{spec}  ({semantics} robustness)", title_justify="left")
    for col, just in (("trace", "left"), ("samples", "right"), ("robustness", "right"),
                      ("satisfied", "center")):
        table.add_column(col, justify=just)  # type: ignore[arg-type]
    for r in results:
        mark = "[green]yes[/green]" if r.satisfied else "[red]no[/red]"
        table.add_row(escape(str(r.path)), str(r.samples), f"{r.robustness:+.6g}", mark)
    out.print(table)
    out.print(f"{sum(r.satisfied for r in results)} of {len(results)} traces satisfy the spec")
    on_edge = [r for r in results if getattr(r, "boundary", False)]
    if on_edge:  # the sign cannot tell there; the Boolean semantics decided (spec.verdict)
        out.print(f"robustness 0 (on the boundary) for {len(on_edge)} trace(s): satisfied is decided by the Boolean "
                  "semantics (>=, <= and 'in' hold at equality; >, < and 'not in' do not)", soft_wrap=True)


@robots_app.callback(invoke_without_command=True)
def robots_list(ctx: typer.Context, as_json: Annotated[bool, typer.Option(
        "--json", help="Print JSON instead of a table.")] = False) -> None:
    """List the robot descriptors (./robots, then $STLCTL_ROBOTS, then the packaged ones; the first of
    a name wins), one line each, with where each comes from."""
    if ctx.invoked_subcommand is not None:
        return
    with boundary():
        from stlctl.api.specs import robot_list

        entries = robot_list()
        if as_json:
            from stlctl.api.jsonout import dumps
            from stlctl.api.scripting import robots_doc

            sys.stdout.write(dumps(robots_doc(entries), indent=2) + "\n")
            return
        # One line per robot where it fits: names never wrap (a user types them), the signal list
        # folds, and the description is shown only on a wide terminal (`robots show` has it whole).
        wide = out.width >= 120
        table = Table(title="robots", title_justify="left")
        for col in ("name", "system", "dt [s]", "x/u"):
            table.add_column(col, no_wrap=True)
        table.add_column("signals", overflow="fold", ratio=1)
        table.add_column("from", no_wrap=True)
        if wide:
            table.add_column("description", no_wrap=True, overflow="ellipsis", max_width=48)
        for entry in entries:
            r = entry.robot
            if r is None:
                row = [escape(entry.name), "[red]invalid[/red]", "", "", escape(entry.error or ""), entry.origin]
            else:
                names = [f"{n}({s.dim})" if s.dim > 1 else n for n, s in r.signals.items()]
                # A fleet has dozens: the first few and a count keep the row short (--json has all).
                sigs = ", ".join(names) if len(names) <= 6 else f"{', '.join(names[:3])}, … ({len(names)})"
                row = [escape(r.name), escape(r.system), f"{r.dt:.4g}", f"{r.n_state}/{r.n_control}", sigs,
                       entry.origin]
            table.add_row(*row, *([escape(entry.summary) if r is not None else ""] if wide else []))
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
    with boundary():
        from stlctl.api.specs import render_scene

        out.print(f"wrote {render_scene(name, out_path, spec, width, height)}", markup=False)
