"""``stlctl specs`` and ``stlctl presets``: what a name finds (./specs or ./presets, the environment
variable, the packaged ones)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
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
            table.add_row(escape(name), origin, escape(str(path)))
        out.print(table)


@app.command("presets")
def presets_cmd(as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
                = False) -> None:
    """List the presets ``--preset NAME`` finds: ./presets, then $STLCTL_PRESETS (colon-separated),
    then the packaged ones; ``stlctl settings --preset NAME --changed`` shows what one sets."""
    with boundary():
        from stlctl.presets import Preset, load_preset, preset_index
        from stlctl.settings import SettingsError

        def load(path: Path) -> Preset:  # one broken file in ./presets does not hide the others
            try:
                return load_preset(path)
            except SettingsError as exc:
                return Preset(path.stem, path, f"INVALID: {exc}", {})

        rows = [(name, origin, load(path)) for name, (path, origin) in preset_index().items()]
        if as_json:
            from stlctl.api.jsonout import dumps

            doc = [{"name": n, "from": o, "path": str(p.path), "description": p.description, "settings": p.settings}
                   for n, o, p in rows]
            sys.stdout.write(dumps(doc, indent=2) + "\n")
            return
        table = Table(title="presets (train --preset NAME; --set still overrides them)", title_justify="left")
        for col in ("name", "from", "description"):
            table.add_column(col, overflow="fold")
        for name, origin, p in rows:
            table.add_row(escape(name), origin, escape(p.description))
        out.print(table)
