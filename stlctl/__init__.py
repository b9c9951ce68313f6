"""stlctl: learn safe robot controllers from Signal Temporal Logic specifications.

The public API is imported lazily (``import stlctl`` stays fast: no torch until it is needed)::

    import stlctl
    spec = stlctl.load_spec("point_mass_reach", robot="point_mass")
    robot = stlctl.load_robot("point_mass")
    ctrl = stlctl.Controller.load("runs/my_run")      # or: ctrl = stlctl.train("point_mass_reach", "point_mass")

See ``docs/api.md``.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> module that defines it (imported on first use)
_LAZY = {
    "load_spec": "stlctl.api.spec_api",
    "Spec": "stlctl.api.spec_api",
    "SignalShapeError": "stlctl.api.spec_api",
    "load_robot": "stlctl.api.controller",
    "Controller": "stlctl.api.controller",
    "UserError": "stlctl.errors",
    "train": "stlctl.api.learn",
    "resume": "stlctl.api.learn",
}
__all__ = ["__version__", "load_spec", "Spec", "SignalShapeError", "load_robot", "Controller", "UserError", "train",
           "resume"]

if TYPE_CHECKING:
    from stlctl.api.controller import Controller, load_robot
    from stlctl.api.learn import resume, train
    from stlctl.api.spec_api import SignalShapeError, Spec, load_spec
    from stlctl.errors import UserError


_SUBMODULES = ("export", "gym")  # documented as stlctl.export.export_run, stlctl.gym.make after `import stlctl`


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value  # cache: the next access is a plain attribute
        return value
    if name in _SUBMODULES:
        return import_module(f"stlctl.{name}")  # importing a submodule sets it on the package
    raise AttributeError(f"module 'stlctl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))
