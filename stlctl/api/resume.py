"""``stlctl train --resume RUN [--cycles K]``: continue a run, or extend a finished one.

A resumed run keeps every setting it was created with (they are what its data and models mean);
the one thing that can change is the number of cycles, upwards: ``--cycles 7`` on a finished
5-cycle run collects with cycle 5's policy (the step a last cycle skips) and trains cycles 6 and
7. The new count is written to the run's ``config.yaml`` and logged in ``metrics.jsonl``. Any
other option given with ``--resume`` is refused with a message, never silently ignored.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from stlctl.settings import SettingsError


def refuse_with_resume(resume: Path, **given: Any) -> None:
    """A SettingsError naming the options (``--seed``, ...) given with ``--resume`` other than ``--cycles``."""
    extra = [name for name, value in given.items() if value not in (None, False, [], ())]
    if extra:
        raise SettingsError(f"--resume {resume} continues the run with the settings it was created with; "
                            f"it takes only --cycles (to extend the run), not {', '.join(extra)}")


def refuse_for_existing(run: Path, spec: Path | None, **given: Any) -> None:
    """``collect --run RUN`` of an existing run continues it as it was created: the options that make a
    new run (``--seed``, ``--set``, ...) and a SPEC other than the run's own are refused, never ignored."""
    extra = [name for name, value in given.items() if value not in (None, False, [], ())]
    if spec is not None:
        from stlctl.resources import find_spec

        try:
            same = (find_spec(spec) or Path(spec)).read_text() == (Path(run) / "spec.stl").read_text()
        except (OSError, UnicodeDecodeError):
            same = False
        if not same:
            extra.insert(0, f"SPEC {spec} (the run's own is its spec.stl)")
    if extra:
        raise SettingsError(f"{run} is an existing run: collect continues it with the settings it was created "
                            f"with; it takes no {', '.join(extra)} (a new --run DIR makes a new run)")


def resume_run(run_dir: Path, cycles: int | None = None, progress: Any = None) -> Any:
    """The run's :class:`~stlctl.loop.context.RunContext`, with ``cycles`` raised to ``cycles`` if given."""
    import yaml

    from stlctl.atomic import atomic_write_text
    from stlctl.loop.context import RunContext

    ctx = RunContext.open(Path(run_dir), progress)
    if cycles is None or cycles == ctx.cfg.cycles:
        return ctx
    if cycles < ctx.cfg.cycles:
        raise SettingsError(f"--cycles {cycles}: {ctx.run.path} already plans {ctx.cfg.cycles} cycles; "
                            "--resume can extend a run, not shorten it")
    config = ctx.run.config()
    config.setdefault("train", {})["cycles"] = int(cycles)
    atomic_write_text(ctx.run.path / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    ctx.run.log("extend", cycles_before=ctx.cfg.cycles, cycles=int(cycles))
    return dataclasses.replace(ctx, cfg=dataclasses.replace(ctx.cfg, cycles=int(cycles)))
