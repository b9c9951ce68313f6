"""Where robot descriptors, specs and presets are found: the working directory, the user's dirs, the package.

The descriptors (``robots/*.yaml``), example specs (``specs/**/*.stl``) and presets
(``presets/*.yaml``, see :mod:`stlctl.presets`) ship inside the package, so an installed wheel has
them. A *name* is looked up in order, the first hit wins:

1. ``./robots`` (``./specs``, ``./presets``) in the current directory, a project's own files;
2. each directory of ``$STLCTL_ROBOTS`` (``$STLCTL_SPECS``, ``$STLCTL_PRESETS``), colon-separated;
3. the packaged ones (``stlctl/resources/robots``, ``.../specs``, ``.../presets``).

A *path* (anything with a suffix ``.yaml``/``.yml``/``.stl`` or that exists) is always taken as it
is. Only the standard library here: every layer may import this module.

>>> find_robot("point_mass").name
'point_mass.yaml'
>>> find_spec("point_mass_reach").name
'point_mass_reach.stl'
>>> sorted(robot_index())[:2]
['baxter', 'firefighting']
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGED = Path(__file__).resolve().parent
PACKAGED_ROBOTS = PACKAGED / "robots"
PACKAGED_SPECS = PACKAGED / "specs"
PACKAGED_PRESETS = PACKAGED / "presets"


def _dirs(local: str, env: str, packaged: Path) -> list[tuple[Path, str]]:
    """``(directory, origin)`` in lookup order; a local dir that *is* the packaged one (the repo's
    symlink) counts as packaged, so a name is never reported twice."""
    out: list[tuple[Path, str]] = []
    here = Path(local)
    if here.is_dir() and here.resolve() != packaged:
        out.append((here, f"./{local}"))
    for part in os.environ.get(env, "").split(os.pathsep):
        if part.strip():
            out.append((Path(part).expanduser(), f"${env}"))
    out.append((packaged, "packaged"))
    return out


def robot_dirs() -> list[tuple[Path, str]]:
    """Descriptor directories in lookup order: ``./robots``, ``$STLCTL_ROBOTS``, packaged."""
    return _dirs("robots", "STLCTL_ROBOTS", PACKAGED_ROBOTS)


def spec_dirs() -> list[tuple[Path, str]]:
    """Spec directories in lookup order: ``./specs``, ``$STLCTL_SPECS``, packaged."""
    return _dirs("specs", "STLCTL_SPECS", PACKAGED_SPECS)


def preset_dirs() -> list[tuple[Path, str]]:
    """Preset directories in lookup order: ``./presets``, ``$STLCTL_PRESETS``, packaged."""
    return _dirs("presets", "STLCTL_PRESETS", PACKAGED_PRESETS)


def _index(dirs: list[tuple[Path, str]], pattern: str, *suffixes: str) -> dict[str, tuple[Path, str]]:
    """Names -> files matching ``pattern + suffix`` for each suffix (``*`` + ``.yaml`` / ``.yml``)."""
    found: dict[str, tuple[Path, str]] = {}
    for d, origin in dirs:
        if not d.is_dir():
            continue
        for suffix in suffixes:  # in one directory x.yaml wins over x.yml
            for p in sorted(d.glob(pattern + suffix)):
                name = p.relative_to(d).as_posix().removesuffix(suffix)
                found.setdefault(name, (p, origin))  # the first directory wins
    return found


def robot_index() -> dict[str, tuple[Path, str]]:
    """Every descriptor name -> ``(path, origin)``, the union of :func:`robot_dirs` (first wins)."""
    return _index(robot_dirs(), "*", ".yaml", ".yml")


def spec_index() -> dict[str, tuple[Path, str]]:
    """Every spec name (``point_mass_reach``, ``examples/temperature``) -> ``(path, origin)``."""
    return _index(spec_dirs(), "**/*", ".stl")


def preset_index() -> dict[str, tuple[Path, str]]:
    """Every preset name (``lean``) -> ``(path, origin)``, the union of :func:`preset_dirs`."""
    return _index(preset_dirs(), "*", ".yaml", ".yml")


def _is_path(text: str, suffixes: tuple[str, ...]) -> bool:
    return Path(text).suffix in suffixes or Path(text).exists()


def find_robot(name_or_path: str | os.PathLike) -> Path | None:
    """The descriptor a name or path means, or None when no directory has that name."""
    text = str(name_or_path)
    if _is_path(text, (".yaml", ".yml")):
        return Path(text)
    hit = robot_index().get(text)
    return hit[0] if hit else None


def find_spec(name_or_path: str | os.PathLike) -> Path | None:
    """The spec a name (``point_mass_reach``) or path (``specs/x.stl``) means, or None."""
    text = str(name_or_path)
    if _is_path(text, (".stl",)):
        return Path(text)
    hit = spec_index().get(text)
    return hit[0] if hit else None


def name_of_missing(path: str | os.PathLike, index: dict[str, tuple[Path, str]]) -> str | None:
    """The name in ``index`` that a path which does not exist most likely meant: ``specs/reach_avoid.stl``
    (the repository's path, run from elsewhere) -> ``reach_avoid``, ``specs/examples/temperature.stl``
    -> ``examples/temperature``; None if no tail of the path names one."""
    parts = Path(path).with_suffix("").parts
    return next(("/".join(parts[i:]) for i in range(len(parts)) if "/".join(parts[i:]) in index), None)
