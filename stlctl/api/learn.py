"""Training from Python: :func:`train` and :func:`resume`, the loop ``stlctl train`` runs.

Both write an ordinary run directory (the same files, the same numbers as the command line for
the same settings and seed) and return the trained :class:`~stlctl.api.controller.Controller`, so
a script reads like stable-baselines3's ``learn`` then ``predict``::

    ctrl = stlctl.train("point_mass_reach", "point_mass", cycles=2, seed=0)
    ctrl.reset()
    u = ctrl.act(x)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stlctl.settings import SettingsError

if TYPE_CHECKING:
    from stlctl.api.controller import Controller
    from stlctl.loop.context import RunContext
    from stlctl.loop.evaluate import CycleEval


def nested_settings(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """``{"improve.lr": 1e-3}`` or ``{"improve": {"lr": 1e-3}}`` (or both) as one nested mapping."""
    if settings is None:
        return {}
    if not isinstance(settings, Mapping):
        raise SettingsError(f"settings: expected a mapping of setting -> value, e.g. {{'improve.lr': 1e-3}}, "
                            f"got {type(settings).__name__}")
    out: dict[str, Any] = {}
    for key, value in settings.items():
        if not isinstance(key, str) or not key.strip():
            raise SettingsError(f"settings: a setting's name must be a non-empty text, got {key!r}")
        *sections, leaf = key.strip().split(".")
        d = out
        for name in sections:
            d = d.setdefault(name, {})
            if not isinstance(d, dict):
                raise SettingsError(f"settings: {key!r}: {name} is a setting, not a section")
        if isinstance(value, Mapping) and isinstance(d.get(leaf), dict):
            d[leaf].update(nested_settings(value))
        else:
            d[leaf] = nested_settings(value) if isinstance(value, Mapping) else value
    return out


def overrides(settings: Mapping[str, Any] | None, preset: str | Path | None = None, **options: Any) -> dict[str, Any]:
    """The preset's settings, then ``settings`` and the dedicated options (``seed``, ``cycles``, ...)
    on top, as one override mapping (applied after the robot's ``train:`` section). ``stlctl train``
    builds its ``--preset``/``--set``/``--seed`` the same way."""
    top = nested_settings(settings)
    top.update({k: v for k, v in options.items() if v is not None})
    if preset is None:
        return top
    from stlctl.loop.config import resolve
    from stlctl.presets import load_preset, merged

    p = load_preset(str(preset))
    resolve(p.settings, f"{p.path}: settings")  # a bad key or value is named in the preset's file
    return merged(p, top)


def train(spec: str | Path, robot: str | Path, run_dir: str | Path | None = None, *, cycles: int | None = None,
          seed: int | None = None, settings: Mapping[str, Any] | None = None, preset: str | Path | None = None,
          device: str | None = None, force: bool = False,
          on_eval: Callable[[CycleEval], None] | None = None) -> Controller:
    """Train a controller for ``spec`` (a ``.stl`` path or a spec's name) on ``robot`` (a name or a
    descriptor path): a new run directory (default ``runs/<date>_<spec>_<robot>_s<seed>``), every
    cycle of model -> policy -> collect -> evaluate, ``report.md``.

    ``settings`` are what ``--set`` takes, typed (``{"improve.n_rollouts": 100}``); ``on_eval`` is
    called with each cycle's evaluation. Silent otherwise. Returns the last cycle's controller."""
    from stlctl.api import training

    ctx = training.new_run(Path(spec), robot, Path(run_dir) if run_dir is not None else None,
                           overrides(settings, preset, seed=seed, cycles=cycles, device=device), force)
    return _train(ctx, on_eval)


def resume(run_dir: str | Path, cycles: int | None = None,
           on_eval: Callable[[CycleEval], None] | None = None) -> Controller:
    """Continue ``run_dir`` from its last finished step with the settings it was created with
    (``cycles`` may extend it); a finished run returns its controller at once."""
    from stlctl.api.resume import resume_run
    from stlctl.runlock import hold, release

    path = Path(run_dir)
    hold(path)  # one writer per run directory, before anything is written
    try:
        ctx = resume_run(path, cycles)
    except BaseException:
        release(path)
        raise
    return _train(ctx, on_eval)


def _train(ctx: RunContext, on_eval: Callable[[CycleEval], None] | None) -> Controller:
    import torch

    from stlctl.api import training
    from stlctl.api.controller import Controller
    from stlctl.robots.urdf_stability import damping_warnings
    from stlctl.runlock import release

    for note in damping_warnings(ctx.robot):
        warnings.warn(note, stacklevel=3)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the command line: one thread, so the numbers equal its numbers
    try:
        training.train(ctx, on_eval)
    finally:
        torch.set_num_threads(threads)
        release(ctx.run.path)
    return Controller.load(ctx.run.path)
