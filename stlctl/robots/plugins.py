"""Systems from outside stlctl: a descriptor's ``system:`` resolved to a class, built-in or the user's.

``system: NAME`` in a robot descriptor is resolved in this order (:func:`system_class`):

1. a built-in registered system (``point_mass``, ``fleet``, ``urdf``, ...);
2. an entry point ``NAME`` in the group ``stlctl.systems`` of an installed package
   (``[project.entry-points."stlctl.systems"] cartpole = "mypkg.cartpole:CartPole"``);
3. ``"package.module:ClassName"``: imported from ``sys.path`` with the descriptor's own directory
   put first for the time of the import, so a ``cartpole.py`` next to ``cartpole.yaml`` is found.

A user class need not subclass :class:`~stlctl.robots.system.System`. Its protocol
(``docs/robots.md``, "Bring your own robot")::

    class MySystem:
        def __init__(self, robot): ...        # robot: the validated RobotSpec (dt, params, ...)
        def reset(self, x0): ...              # put the system in state x0; return None or the state
        def step(self, u): ...                # one control period; return the next state (n,)
        def close(self): ...                  # optional
        def render(self, path, regions, width, height): ...   # optional, writes a PNG
        def sample_initial_state(self, rng): ...              # optional; default: init low/high
        @classmethod
        def check_descriptor(cls, robot): ... # optional; raise DescriptorError for bad params
        @staticmethod
        def signal_maps(params): ...          # optional: {name: fn(states) -> tensor | (dim, fn)}

It is wrapped in :class:`~stlctl.robots.user_system.UserSystem`, which adds what stlctl needs
(dt, clipping to the control box, output checks) and probes the class once when the descriptor
loads. Every problem is a :class:`~stlctl.robots.descriptor.DescriptorError` on the key ``system``.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.metadata
import importlib.util
import shutil
import sys
from pathlib import Path

import yaml

from stlctl.robots.errors import DescriptorError
from stlctl.robots.system import System, register_system, systems
from stlctl.robots.user_system import describe, to_stderr, wrap

GROUP = "stlctl.systems"


def _err(path: Path | str, message: str) -> DescriptorError:
    return DescriptorError(path, "system", message)


def system_class(name: object, descriptor: Path | str, search_dir: Path | str | None = None) -> type[System]:
    """The System class for ``system: name`` in the descriptor at ``descriptor`` (see module doc).

    ``search_dir`` is where a ``module:Class`` module is looked for first (default: the descriptor's
    directory; a run directory's copy of a descriptor passes the original's). A user class is wrapped
    and registered under ``name``, so ``RobotSpec.make_system`` and forked worker processes find it
    like a built-in one.
    """
    registry = systems()
    if isinstance(name, str) and name in registry:
        if ":" not in name:
            return registry[name]
        # a user's class an earlier descriptor registered: is it this descriptor's module too?
        where = Path(search_dir) if search_dir is not None else Path(descriptor).parent
        _not_shadowed(name.partition(":")[0].strip().split(".")[0], where.resolve(), descriptor)
        if not _edited(name.partition(":")[0].strip()):
            return registry[name]
    if not isinstance(name, str) or not name.strip():
        raise _err(descriptor, f"expected a system name or 'package.module:ClassName', got {name!r}")
    eps = {ep.name: ep for ep in entry_points()}
    if name in eps:
        ep = eps[name]
        try:
            with to_stderr():
                user_cls = ep.load()
        except Exception as exc:  # noqa: BLE001 - any failure of the user's package is reported
            raise _err(descriptor, f"entry point {name!r} ({ep.value}) of group {GROUP} cannot be loaded: "
                       f"{describe(exc)}") from None
        label = f"{name} ({ep.value})"
    elif ":" in name:
        where = Path(search_dir) if search_dir is not None else Path(descriptor).parent
        user_cls = import_class(name, where.resolve(), descriptor)
        label = name
    else:
        known = sorted(set(registry) | set(eps))
        raise _err(descriptor, f"unknown system {name!r} (registered: {', '.join(known)}; or "
                   f"'package.module:ClassName' for your own class, see docs/robots.md)")
    if not isinstance(user_cls, type):
        raise _err(descriptor, f"{label} is a {type(user_cls).__name__}, not a class")
    return register_system(name)(wrap(user_cls, label))


def entry_points() -> list[importlib.metadata.EntryPoint]:
    """The installed ``stlctl.systems`` entry points (name -> ``module:Class``)."""
    return list(importlib.metadata.entry_points(group=GROUP))


def import_class(target: str, directory: Path, descriptor: Path | str) -> object:
    """``"package.module:Attr.Path"`` imported with ``directory`` first on ``sys.path``."""
    module_name, _, attr = target.partition(":")
    module_name, attr = module_name.strip(), attr.strip()
    if not module_name or not attr:
        raise _err(descriptor, f"expected 'package.module:ClassName', got {target!r}")
    if module_name.endswith(".py") or "/" in module_name or "\\" in module_name:  # a file path: say what to write
        parts = [part for part in module_name.removesuffix(".py").replace("\\", "/").split("/")
                 if part not in ("", ".")]
        hint = (f"'{'.'.join(parts)}:{attr}'" if ".." not in parts
                else f"'{parts[-1]}:{attr}' with its directory on PYTHONPATH")
        raise _err(descriptor, f"{target!r} names a file; name the module instead: {hint} (a module is looked for "
                   "in the descriptor's directory, then on sys.path)")
    _not_shadowed(module_name.split(".")[0], directory, descriptor)
    added = str(directory) not in sys.path
    if added:
        sys.path.insert(0, str(directory))
    try:
        with to_stderr():  # a module may print when imported
            module = importlib.import_module(module_name)
            if _edited(module_name):  # changed on disk since imported (a notebook): the new code, which the run copies
                _drop_bytecode(module)
                module = importlib.reload(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (module_name == exc.name or module_name.startswith(exc.name + ".")):
            raise _err(descriptor, f"no module {module_name!r} in {directory} (the descriptor's directory) "
                       "or on sys.path (PYTHONPATH)") from None
        raise _err(descriptor, f"importing module {module_name!r} failed: {describe(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - a SyntaxError or any error the user's module raises
        raise _err(descriptor, f"importing module {module_name!r} failed: {describe(exc)}") from None
    finally:
        if added:
            sys.path.remove(str(directory))
    _IMPORTED[module_name] = _source_digest(module)
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            where = getattr(module, "__file__", module_name)
            raise _err(descriptor, f"module {module_name!r} ({where}) has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


# module name -> digest of its source when stlctl imported it, to notice a module edited since
_IMPORTED: dict[str, str | None] = {}


def _source_digest(module: object) -> str | None:
    where = getattr(module, "__file__", None)
    try:
        return hashlib.sha256(Path(where).read_bytes()).hexdigest() if where else None
    except OSError:
        return None


def _drop_bytecode(module: object) -> None:
    """Remove the module's cached ``.pyc``: an edit within the same second and of the same size (gain
    0.1 -> 0.5) passes the cache's mtime-and-size check, and reload would run the old code."""
    where = getattr(module, "__file__", None)
    if where:
        with contextlib.suppress(OSError, ValueError, NotImplementedError):
            Path(importlib.util.cache_from_source(where)).unlink(missing_ok=True)


def _edited(module_name: str) -> bool:
    """Whether the user's module stlctl imported has other source on disk now: Python would keep
    running the old code (it imports a module once), while a run directory copies the new file."""
    module = sys.modules.get(module_name)
    if module is None or module_name not in _IMPORTED:
        return False
    now = _source_digest(module)
    return now is not None and now != _IMPORTED[module_name]


def _not_shadowed(top: str, directory: Path, descriptor: Path | str) -> None:
    """Refuse a module next to the descriptor that Python would not import because a module of that
    name is already imported from elsewhere (another robot's ``dynamics.py``, the standard library's
    ``random``): the class would silently come from the other file. The same code (a run directory's
    copy of the module) is fine."""
    mine = next((p for p in (directory / f"{top}.py", directory / top) if p.is_file() or (p / "__init__.py").is_file()),
                None)
    loaded = sys.modules.get(top)
    if mine is None or loaded is None:
        return
    where = getattr(loaded, "__file__", None)
    theirs = None if where is None else Path(where) if mine.suffix == ".py" else Path(where).parent
    if theirs is not None and (theirs.resolve() == mine.resolve() or _same_code(mine, theirs)):
        return
    raise _err(descriptor, f"{mine} cannot be imported: this process already has a module {top!r} "
               f"({theirs or 'built into Python'}) and Python imports a module once per process; give your "
               "module another name")


def _same_code(a: Path, b: Path) -> bool:
    """Whether two module files, or two package directories' ``.py`` files, hold the same bytes."""
    if a.is_file() or b.is_file():
        return a.is_file() and b.is_file() and a.read_bytes() == b.read_bytes()
    files_a = sorted(p.relative_to(a) for p in a.rglob("*.py"))
    return files_a == sorted(p.relative_to(b) for p in b.rglob("*.py")) and all(
        (a / f).read_bytes() == (b / f).read_bytes() for f in files_a)


def copy_user_modules(descriptor: Path, dest: Path) -> list[Path]:
    """Copy the module a descriptor's ``system: "mod:Class"`` names into ``dest``, if it lies next to
    the descriptor (``mod.py``, or the package directory ``mod/``), and the other modules this process
    imported from the descriptor's directory (``mod.py``'s ``from helpers import K``); returns what was
    copied.

    A run directory keeps a copy of its descriptor; with this copy of the code beside it, resuming or
    evaluating the run imports the same dynamics its data came from (a helper left behind made that
    import fail: the descriptor's directory is on the import path only while the module is imported).
    Modules found elsewhere on ``sys.path`` (installed packages, entry points) are not copied: they
    resolve from there again.
    """
    try:
        raw = yaml.safe_load(Path(descriptor).read_text())
    except (OSError, yaml.YAMLError):
        return []
    system = raw.get("system") if isinstance(raw, dict) else None
    if not isinstance(system, str) or ":" not in system:
        return []
    top = system.partition(":")[0].strip().split(".")[0]
    here = Path(descriptor).resolve().parent
    if here == Path(dest).resolve():
        return []
    copied = []
    for name in sorted({top} | _imported_from(here)):
        if (here / name).is_dir():
            shutil.copytree(here / name, Path(dest) / name, ignore=shutil.ignore_patterns("__pycache__"),
                            dirs_exist_ok=True)
            copied.append(Path(dest) / name)
        elif (here / f"{name}.py").is_file():
            shutil.copy2(here / f"{name}.py", Path(dest) / f"{name}.py")
            copied.append(Path(dest) / f"{name}.py")
    return copied


def _imported_from(directory: Path) -> set[str]:
    """Top-level modules and packages this process imported from ``directory`` as top-level names (not
    stlctl itself, not a script run from there as ``__main__``)."""
    out = set()
    for name, module in list(sys.modules.items()):
        where = getattr(module, "__file__", None)
        if not where or name == "__main__" or name.split(".")[0] == "stlctl":
            continue
        try:
            first = Path(where).resolve().relative_to(directory).parts[0]
        except ValueError:
            continue
        if first.removesuffix(".py") == name.split(".")[0]:
            out.add(name.split(".")[0])
    return out
