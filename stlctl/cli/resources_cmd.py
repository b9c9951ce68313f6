"""``stlctl specs``: the spec files found by name (./specs, $STLCTL_SPECS, the packaged examples)."""

from __future__ import annotations

import sys
from typing import Annotated

import typer
from rich.table import Table

from stlctl.cli.app import app, boundary, out


@app.command("specs")
def specs_cmd(as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False) -> None:
    """List the specs a name finds (``stlctl check point_mass_reach``): ./specs, then $STLCTL_SPECS
    (colon-separated), then the packaged ones; the first of a name wins."""
    with boundary():
        from stlctl.resources import spec_index

        index = spec_index()
        if as_json:
            from stlctl.api.jsonout import dumps

            doc = [{"name": n, "path": str(p), "from": origin} for n, (p, origin) in index.items()]
            sys.stdout.write(dumps(doc, indent=2) + "\n")
            return
        table = Table(title="specs (use the name wherever a SPEC is asked for)", title_justify="left")
        for col in ("name", "from", "path"):
            table.add_column(col, overflow="fold")
        for name, (path, origin) in index.items():
            table.add_row(name, origin, str(path))
        out.print(table)
