"""Named bundles of training settings (``--preset lean``): a YAML file of overrides and why.

A preset file is a mapping with a ``description`` (one line, shown in listings) and ``settings``,
nested like a descriptor's ``train:`` section::

    description: 40 initial exploration runs instead of 100 (120 system runs instead of 180)
    settings:
      n_init_runs: 40

Precedence when a run is made: defaults < the robot descriptor's ``train:`` section < the preset <
``--set`` and the dedicated options (``--seed``, ``--cycles``). The resolved values are what the
run's ``config.yaml`` records, so a run made with a preset reloads and resumes without it.

A *name* is looked up like a robot or spec name (:mod:`stlctl.resources`): ``./presets``, then
each directory of ``$STLCTL_PRESETS``, then the packaged ones (``stlctl/resources/presets``);
anything ending in ``.yaml``/``.yml``, or naming an existing file, is taken as a path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stlctl.resources import PACKAGED_PRESETS, preset_index
from stlctl.settings import SettingsError

__all__ = ["PACKAGED_PRESETS", "Preset", "find_preset", "load_preset", "merged", "preset_index"]
KNOWN_KEYS = ("description", "settings")


@dataclass(frozen=True)
class Preset:
    name: str
    path: Path
    description: str
    settings: dict[str, Any]


def find_preset(name_or_path: str | os.PathLike) -> Path:
    """The file a preset name or path means; a SettingsError listing the known names if none."""
    text = str(name_or_path)
    if Path(text).suffix in (".yaml", ".yml") or Path(text).is_file():  # a folder named like a preset is not one
        if not Path(text).is_file():
            raise SettingsError(f"--preset {text}: no such file")
        return Path(text)
    index = preset_index()
    hit = index.get(text)
    if hit is None:
        known = ", ".join(sorted(index)) or "none"
        raise SettingsError(f"--preset {text!r}: unknown preset (known: {known}; or give a path to a .yaml)")
    return hit[0]


def load_preset(name_or_path: str | os.PathLike) -> Preset:
    """The preset a name or path means, its file checked for shape (the settings themselves are
    checked when applied, with the file named in the message)."""
    import yaml

    path = find_preset(name_or_path)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise SettingsError(f"{path}: cannot read the preset ({exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise SettingsError(f"{path}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(raw, dict):
        raise SettingsError(f"{path}: expected a mapping with 'description' and 'settings'")
    extra = sorted(set(raw) - set(KNOWN_KEYS))
    if extra:
        raise SettingsError(f"{path}: unknown key {extra[0]!r} (known: {', '.join(KNOWN_KEYS)})")
    settings = raw.get("settings")
    if not isinstance(settings, dict) or not settings:
        raise SettingsError(f"{path}: settings: expected a non-empty mapping of training settings")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise SettingsError(f"{path}: description: expected one line of text")
    return Preset(path.stem, path, desc.strip(), settings)


def merged(preset: Preset, overrides: dict[str, Any]) -> dict[str, Any]:
    """``preset.settings`` with ``overrides`` on top (nested mappings merged key by key)."""
    def merge(low: dict[str, Any], high: dict[str, Any]) -> dict[str, Any]:
        out = dict(low)
        for k, v in high.items():
            out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
        return out

    return merge(preset.settings, overrides)
